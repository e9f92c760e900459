"""``monocap lift --formats``: what is written, what the report lists, and how the files agree.

Keypoint-file input (no detector), ``--method kcs`` (fast, no model)."""
import argparse
import csv
import json
import os

import numpy as np
import pytest

from monocap.cli import main
from monocap.errors import InputError
from monocap.export import DEFAULT_FORMATS, LIFT_FORMATS, parse_formats

KCS = ["--method", "kcs", "-q"]


def _walk(tmp_path):
    import sys
    sys.path.insert(0, os.path.dirname(__file__))
    from test_pipeline import _openpose_walk          # 30 frames, frame 7 without a person
    _openpose_walk(tmp_path / "op")
    return tmp_path / "op"


def _rc(argv) -> int:
    try:
        return main(argv)
    except SystemExit as e:                          # argparse's own errors
        return e.code


def test_parse_formats():
    assert parse_formats("trc, JSON,trc") == ("json", "trc")        # canonical order, no repeats
    assert parse_formats(["angles", "npz"]) == ("npz", "angles")
    assert parse_formats("all") == LIFT_FORMATS
    assert DEFAULT_FORMATS == ("npz", "json", "csv", "bvh", "html", "video")
    with pytest.raises(InputError, match=r"unknown formats 'fbx', 'xlsx'; choose from "
                                         r"npz,json,csv,bvh,html,video,trc,c3d,angles"):
        parse_formats("json,fbx,xlsx")
    with pytest.raises(InputError, match="no format given"):
        parse_formats(" , ")


def test_unknown_format_is_one_line_and_writes_nothing(tmp_path, capsys):
    op = _walk(tmp_path)
    assert _rc(["lift", str(op), "-o", str(tmp_path / "out"), "--formats", "json,fbx", *KCS]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "unknown format 'fbx'" in err and "npz,json,csv,bvh,html,video,trc,c3d,angles" in err
    assert not (tmp_path / "out").exists()
    assert _rc(["lift", str(op), "-o", str(tmp_path / "out"), "--formats", "json,video", "--render", "none",
                *KCS]) == 2
    assert "--render is none" in capsys.readouterr().err and not (tmp_path / "out").exists()


def test_only_the_asked_files_and_the_report_lists_them(tmp_path, capsys):
    op = _walk(tmp_path)
    out = tmp_path / "out"
    assert main(["lift", str(op), "-o", str(out), "--formats", "angles,trc", "--method", "kcs"]) == 0   # no -q
    assert sorted(p.name for p in out.iterdir()) == ["op.trc", "op_angles.csv", "report.json"]
    rep = json.loads((out / "report.json").read_text())
    assert rep["formats"] == ["trc", "angles"] and set(rep["outputs"]) == {"trc", "angles"}
    assert "outputs in" in (msg := capsys.readouterr().out) and "op.trc, op_angles.csv, report.json" in msg
    assert rep["bvh_fit_error_mm"]["mean"] is None                     # no BVH, no fit


def test_every_format_agrees_with_the_json(tmp_path):
    ezc3d = pytest.importorskip("ezc3d")
    from monocap.angles import ANGLE_NAMES, joint_angles
    from monocap.io.bvh import read_bvh
    from monocap.io.trc import read_trc
    from monocap.kinematics import floor_height
    from monocap.skeleton import get_skeleton
    op = _walk(tmp_path)
    out = tmp_path / "out"
    assert main(["lift", str(op), "-o", str(out), "--formats", "npz,json,csv,bvh,html,trc,c3d,angles", "--fps", "25",
                 "--render", "none", *KCS]) == 0
    rep = json.loads((out / "report.json").read_text())
    assert set(rep["outputs"]) == {"npz", "json", "csv", "bvh", "viewer", "trc", "c3d", "angles"}
    # the report lists every file written, and every output has the permissions of a plain new file
    assert sorted(p.name for p in out.iterdir()) == sorted([os.path.basename(v) for v in rep["outputs"].values()]
                                                           + ["report.json"])
    umask = os.umask(0)
    os.umask(umask)
    assert {oct(p.stat().st_mode & 0o777) for p in out.iterdir()} == {oct(0o666 & ~umask)}
    sk = get_skeleton("h36m17")
    doc = json.loads((out / "op.json").read_text())
    world = np.array([[fr["joints_3d"][n] for n in sk.joints] if fr["joints_3d"] else np.full((17, 3), np.nan)
                      for fr in doc["frames"]])
    lifted = np.isfinite(world).all((1, 2))
    assert lifted.sum() == 29 and not lifted[7]
    floor = floor_height(world, sk)
    on_floor = world - np.array([0.0, floor, 0.0])
    # TRC: the JSON's positions in mm, standing on y = 0, frame 7 empty, time at 25 fps
    trc = read_trc(out / "op.trc")
    assert trc.rate == 25.0 and trc.units == "mm" and trc.markers[9] == "Neck_Nose"
    np.testing.assert_allclose(trc.positions_m, on_floor, atol=2e-5, equal_nan=True)     # JSON: 5 decimals of a metre
    assert abs(np.nanmin(trc.positions_m[:, [3, 6], 1])) < 1e-6
    np.testing.assert_allclose(trc.times_s, np.arange(30) / 25, atol=1e-6)
    # C3D: the same points, residual -1 in frame 7
    c = ezc3d.c3d(str(out / "op.c3d"))
    X = c["data"]["points"][:3].transpose(2, 1, 0) / 1000
    np.testing.assert_allclose(X, on_floor, atol=2e-5, equal_nan=True)
    assert (c["data"]["meta_points"]["residuals"][0][:, 7] == -1).all()
    assert c["parameters"]["POINT"]["RATE"]["value"][0] == 25.0
    # BVH: on the floor too, and within the fit error of the JSON
    m = read_bvh(out / "op.bvh", scale=0.01, include_end_sites=False)
    assert m.fps == 25.0 and abs(m.poses_3d[:, [3, 6], 1].min()) < 1e-6
    err = np.linalg.norm(m.poses_3d - on_floor, axis=-1)[lifted] * 1000
    assert err.mean() < 2 * rep["bvh_fit_error_mm"]["mean"] + 1
    # angles: those of the JSON's poses, frame 7 empty with its reason
    with open(out / "op_angles.csv") as fh:
        rows = list(csv.reader(fh))
    assert rows[8][:3] == ["7", "0.280000", "no person"] and rows[8][3:] == [""] * len(ANGLE_NAMES)
    a = joint_angles(world)
    got = np.array([[float(v) if v else np.nan for v in r[3:]] for r in rows[1:]])
    np.testing.assert_allclose(got, np.stack([a[n] for n in ANGLE_NAMES], 1), atol=0.01, equal_nan=True)


def test_photos_get_no_motion_files(tmp_path):
    op = _walk(tmp_path)
    out = tmp_path / "out"
    assert main(["lift", str(op), "-o", str(out), "--mode", "photos", "--formats", "json,bvh,trc,angles",
                 "--method", "repnet", "-q"]) == 0
    rep = json.loads((out / "report.json").read_text())
    assert set(rep["outputs"]) == {"json", "angles"}
    assert any(n.startswith("bvh, trc: not written for photos") for n in rep["notes"])


def test_batch_passes_formats_and_keeps_old_ledgers_valid():
    from monocap.batch.options import lift_options, run_lift_kwargs
    from monocap.cliargs import add_lift_options
    p = argparse.ArgumentParser()
    add_lift_options(p)
    opts = lift_options(p.parse_args(["--method", "kcs", "--formats", "trc,json"]))
    assert opts["formats"] == ["json", "trc"] and run_lift_kwargs(opts)["formats"] == ["json", "trc"]
    plain = lift_options(p.parse_args(["--method", "kcs"]))
    assert "formats" not in plain and run_lift_kwargs(plain)["formats"] is None     # the ledger's options as before
    with pytest.raises(SystemExit):
        p.parse_args(["--formats", "gltf"])
