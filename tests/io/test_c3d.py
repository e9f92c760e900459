"""C3D points through ezc3d: labels, rate, units, values and missing frames as ezc3d reads them back."""
import sys

import numpy as np
import pytest

from monocap.errors import InputError
from monocap.io.c3d import write_c3d
from monocap.io.trc import marker_labels


@pytest.fixture
def walk():
    from monocap.data import demo_walk
    P, sk = demo_walk()
    P = P[:24] + np.array([0.3, 0.9, -4.0])          # a person 4 m from the camera: mm values in the thousands
    P[[6, 7]] = np.nan                                # two frames without a person
    P[10, 13] = np.nan                                # one missing joint (LWrist)
    return P, sk


def test_ezc3d_reads_labels_rate_units_values_and_gaps(tmp_path, walk):
    ezc3d = pytest.importorskip("ezc3d")
    P, sk = walk
    path = write_c3d(tmp_path / "walk.c3d", P, sk.joints, 50.0)
    assert oct(path.stat().st_mode & 0o777) == oct(0o666 & ~_umask())
    c = ezc3d.c3d(str(path))
    point = c["parameters"]["POINT"]
    assert point["LABELS"]["value"] == marker_labels(sk.joints) and "Neck_Nose" in point["LABELS"]["value"]
    assert point["RATE"]["value"][0] == 50.0 and c["header"]["points"]["frame_rate"] == 50.0
    assert point["UNITS"]["value"] == ["mm"]
    assert c["header"]["points"]["size"] == 17
    X = c["data"]["points"][:3].transpose(2, 1, 0)             # (T, M, 3) mm
    assert X.shape == (24, 17, 3)
    res = c["data"]["meta_points"]["residuals"][0].T           # (T, M)
    ok = np.isfinite(P).all(-1)
    np.testing.assert_array_equal(res < 0, ~ok)                # residual -1 exactly where missing ...
    assert (res[~ok] == -1).all() and (res[ok] == 0).all()
    assert np.isnan(X[~ok]).all()                              # ... and ezc3d returns NaN there
    assert np.abs(X[ok] - P[ok] * 1000).max() < 1e-3           # float storage: within a micrometre


def test_an_independent_c3d_reader_agrees(tmp_path, walk):
    c3d = pytest.importorskip("c3d")                          # the pure-Python `c3d` package, where installed
    P, sk = walk
    path = write_c3d(tmp_path / "walk.c3d", P, sk.joints, 50.0)
    with open(path, "rb") as fh:
        r = c3d.Reader(fh)
        assert r.point_rate == 50.0 and [s.strip() for s in r.point_labels] == marker_labels(sk.joints)
        frames = [pts for _, pts, _ in r.read_frames()]
    F = np.array(frames)                                       # (T, M, 5): x, y, z, residual, cameras
    ok = np.isfinite(P).all(-1)
    assert (F[~ok, 3] == -1).all() and (F[ok, 3] >= 0).all()
    assert np.abs(F[ok, :3] - P[ok] * 1000).max() < 1e-3


def test_without_ezc3d_the_error_says_what_to_install(tmp_path, monkeypatch, walk):
    monkeypatch.setitem(sys.modules, "ezc3d", None)            # `import ezc3d` now raises ImportError
    P, sk = walk
    with pytest.raises(InputError, match=r"pip install 'monocap\[biomech\]'"):
        write_c3d(tmp_path / "walk.c3d", P, sk.joints, 30.0)
    from monocap.export import parse_formats
    with pytest.raises(InputError, match="biomech"):
        parse_formats("json,c3d")                              # refused before any work
    assert parse_formats("json,trc") == ("json", "trc")
    assert not (tmp_path / "walk.c3d").exists()


def test_bad_shapes_are_refused(tmp_path, walk):
    pytest.importorskip("ezc3d")
    P, sk = walk
    with pytest.raises(InputError, match=r"\(T, 2, 3\)"):
        write_c3d(tmp_path / "x.c3d", P, ["a", "b"], 30.0)
    with pytest.raises(InputError, match="fps"):
        write_c3d(tmp_path / "x.c3d", P, sk.joints, float("nan"))


def _umask() -> int:
    import os
    m = os.umask(0)
    os.umask(m)
    return m
