"""TRC marker files: the header and rows as OpenSim's two readers parse them.

``_opensim_legacy_read`` below re-implements, independently of :mod:`monocap.io.trc`, the parsing of
OpenSim's ``MarkerData::readTRCFile`` (OpenSim 3 and the 4.x Scale tool): header values read one
whitespace token at a time, marker names as tab-delimited strings, and data as numbers where three
tabs in a row are a missing marker.  :func:`monocap.io.trc.read_trc` follows ``TRCFileAdapter``
(OpenSim 4): exact keys, ``X<i>/Y<i>/Z<i>`` labels, rows of exactly ``2 + 3 M`` cells.  A file must
pass both; with the ``opensim`` package installed, OpenSim itself reads it too.
"""
import numpy as np
import pytest

from monocap.errors import InputError
from monocap.io.trc import marker_labels, read_trc, write_trc
from monocap.skeleton import get_skeleton


def _opensim_legacy_read(path):
    """MarkerData::readTRCFile, step by step: header dict, marker names, frames [(frame, time, (M, 3))]."""
    lines = open(path, newline="").read().split("\n")
    l1 = lines[0].split()
    assert l1[0] == "PathFileType" and l1[1] in ("3", "4")
    vals = lines[2].split()
    header = dict(DataRate=float(vals[0]), CameraRate=float(vals[1]), NumFrames=int(vals[2]), NumMarkers=int(vals[3]),
                  Units=vals[4], OrigDataRate=float(vals[5]), OrigDataStartFrame=int(vals[6]),
                  OrigNumFrames=int(vals[7]))
    # line 4: 'Frame#' and 'Time' as whitespace tokens, then tab-delimited marker names
    rest = lines[3]
    for word in ("Frame#", "Time"):
        rest = rest.lstrip()
        assert rest.startswith(word)
        rest = rest[len(word):]
    names = [n for n in rest.split("\t") if n.strip()]
    assert len(names) >= header["NumMarkers"], "Could not read all marker names"
    frames = []
    for line in lines[5:]:
        if not line.strip():
            continue
        # readIntegerFromString / readDoubleFromString: one whitespace-delimited token each
        s = line.lstrip(" ")
        tok, s = s.split("\t", 1)
        frame = int(tok)
        s = s.lstrip(" ")
        tok, s = (s.split("\t", 1) + [""])[:2]
        time = float(tok)
        s = "\t" + s
        coords = []
        while s and len(coords) < header["NumMarkers"]:
            vec, tabs = [], 0
            while s and len(vec) < 3:
                if s[0] == "\t":
                    tabs += 1
                    s = s[1:]
                else:
                    end = len(s) if "\t" not in s else s.index("\t")
                    vec.append(float(s[:end]))
                    s = s[end:]
                    tabs = 0
                if tabs == 3:                 # three tabs in a row: the marker is missing
                    vec = [np.nan] * 3
            if len(vec) < 3:
                break
            coords.append(vec)
        assert len(coords) == header["NumMarkers"], f"frame {frame}: {len(coords)} markers"
        frames.append((frame, time, np.array(coords)))
    assert len(frames) == header["NumFrames"]
    return header, names[:header["NumMarkers"]], frames


@pytest.fixture
def walk():
    from monocap.data import demo_walk
    P, sk = demo_walk()
    P = P[:20] + np.array([0.3, 0.9, -2.0])
    P[5] = np.nan                              # a frame without a person
    P[9, 3] = np.nan                           # one missing marker (RFoot)
    P[11, -1] = np.nan                         # the last marker missing: the row must keep its length
    return P, sk


def test_header_lines_exactly(tmp_path, walk):
    P, sk = walk
    path = write_trc(tmp_path / "walk.trc", P, sk.joints, 30.0)
    lines = path.read_text().split("\n")
    assert lines[0] == "PathFileType\t4\t(X/Y/Z)\twalk.trc"
    assert lines[1] == "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames"
    assert lines[2] == "30\t30\t20\t17\tmm\t30\t1\t20"
    assert lines[3] == "Frame#\tTime\t" + "".join(f"{n}\t\t\t" for n in marker_labels(sk.joints))
    assert "Neck_Nose\t" in lines[3] and "/" not in lines[3]
    assert lines[4] == "\t\t" + "".join(f"X{i}\tY{i}\tZ{i}\t" for i in range(1, 18))
    assert lines[5] == "" and lines[6].startswith("1\t0.000000\t")
    rows = lines[6:-1]
    assert len(rows) == 20 and lines[-1] == ""
    # every row: 2 + 3 x 17 cells, each followed by a tab, missing ones empty
    assert all(r.count("\t") == 2 + 51 and r.endswith("\t") for r in rows)
    assert rows[5] == "6\t0.166667\t" + "\t" * 51


def test_opensim_legacy_parse_gives_the_markers_in_mm(tmp_path, walk):
    P, sk = walk
    path = write_trc(tmp_path / "walk.trc", P, sk.joints, 30.0)
    header, names, frames = _opensim_legacy_read(path)
    assert header["DataRate"] == header["CameraRate"] == header["OrigDataRate"] == 30.0
    assert header["Units"] == "mm" and header["NumMarkers"] == 17 and header["OrigDataStartFrame"] == 1
    assert names == marker_labels(sk.joints)
    X = np.array([f[2] for f in frames]) / 1000
    assert [f[0] for f in frames] == list(range(1, 21))
    np.testing.assert_allclose([f[1] for f in frames], np.arange(20) / 30, atol=1e-6)
    ok = np.isfinite(P).all(-1)
    assert (np.isfinite(X).all(-1) == ok).all()           # missing exactly where they were missing
    np.testing.assert_allclose(X[ok], P[ok], atol=1e-8)   # 5 decimals of a millimetre


def test_read_trc_round_trip_and_units(tmp_path, walk):
    P, sk = walk
    for units in ("mm", "m"):
        d = read_trc(write_trc(tmp_path / f"walk_{units}.trc", P, sk.joints, 25.0, units=units))
        assert d.units == units and d.rate == 25.0 and d.markers == marker_labels(sk.joints)
        np.testing.assert_allclose(d.positions_m, P, atol=1e-5 if units == "m" else 1e-8, equal_nan=True)
        np.testing.assert_array_equal(d.frame_numbers, np.arange(1, 21))


def test_bad_input_and_malformed_files(tmp_path, walk):
    P, sk = walk
    with pytest.raises(InputError, match=r"\(T, 3, 3\)"):
        write_trc(tmp_path / "x.trc", P, ["a", "b", "c"], 30)
    with pytest.raises(InputError, match="distinct"):
        write_trc(tmp_path / "x.trc", P[:, :2], ["a/b", "a_b"], 30)
    with pytest.raises(InputError, match="fps"):
        write_trc(tmp_path / "x.trc", P, sk.joints, 0)
    assert not (tmp_path / "x.trc").exists()
    good = write_trc(tmp_path / "g.trc", P, sk.joints, 30).read_text().split("\n")

    def broken(k, line):
        bad = list(good)
        bad[k] = line
        p = tmp_path / "bad.trc"
        p.write_text("\n".join(bad))
        return p
    with pytest.raises(InputError, match="line 2"):
        read_trc(broken(1, good[1].replace("CameraRate\t", "")))
    with pytest.raises(InputError, match="line 4"):
        read_trc(broken(3, good[3].replace("Head\t", "")))
    with pytest.raises(InputError, match="line 5: expected Y2"):
        read_trc(broken(4, good[4].replace("Y2", "Q2")))
    with pytest.raises(InputError, match="line 8: 52 cells, expected 53"):
        read_trc(broken(7, good[7][:-1].rsplit("\t", 1)[0] + "\t"))


def test_opensim_itself_reads_it(tmp_path, walk, monkeypatch):
    monkeypatch.chdir(tmp_path)                      # opensim writes opensim.log into the working folder
    opensim = pytest.importorskip("opensim")        # not a dependency: ~70 MB; runs where it is installed
    P, sk = walk
    path = write_trc(tmp_path / "walk.trc", P, sk.joints, 30.0)
    table = opensim.TimeSeriesTableVec3(str(path))
    assert table.getNumRows() == 20 and table.getNumColumns() == 17
    assert list(table.getColumnLabels()) == marker_labels(sk.joints)
    assert table.getTableMetaDataAsString("Units") == "mm"
    X = np.array([[list(table.getRowAtIndex(t)[m].to_numpy()) for m in range(17)] for t in range(20)]) / 1000
    np.testing.assert_allclose(X, P, atol=1e-8, equal_nan=True)
    np.testing.assert_allclose(np.array(table.getIndependentColumn()), np.arange(20) / 30, atol=1e-6)


def test_lift_skeleton_labels_are_valid_opensim_names():
    labels = marker_labels(get_skeleton("h36m17").joints)
    assert all(lab.replace("_", "").isalnum() for lab in labels) and len(set(labels)) == 17
