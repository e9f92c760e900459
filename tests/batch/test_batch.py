"""``monocap batch`` with the local engine: items, stems, the ledger, skip / retry, exit codes, dead
workers, and the same numbers as ``monocap lift``.  Keypoint-file items (no detector) except one video."""
from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

from batch_items import die_always, die_first_time, keypoints_file, ledger  # noqa: E402
from monocap.batch_cli import make_engine  # noqa: E402
from monocap.batch import (LEDGER_NAME, Ledger, LocalEngine, assign_stems, discover_items, is_complete,
                           run_batch)
from monocap.batch.folders import clean_leftovers
from monocap.cli import main
from monocap.errors import InputError
from monocap.io.npz import load_monocap_npz

KCS = ["--method", "kcs", "--render", "none", "--workers", "2", "-q"]






def _options(**kw) -> dict:
    o = {"method": "kcs", "model": None, "basis": None, "mode": "auto", "refine": "auto", "fit_2d": "auto",
         "focal": None, "fps": None, "render": "none", "tracking": "auto"}
    o.update(kw)
    return o


def test_discover_items_folders_lists_and_exclusions(tmp_path):
    d = tmp_path / "data"
    keypoints_file(d / "a.npz")
    (d / "b.json").write_text("{}")
    (d / "clip.mp4").write_bytes(b"")
    (d / "notes.txt").write_text("not an item")
    (d / "frames").mkdir()
    (d / "frames" / "f_001.png").write_bytes(b"")
    (d / "frames" / "f_002.png").write_bytes(b"")
    (d / "openpose").mkdir()
    (d / "openpose" / "x_000000000000_keypoints.json").write_text("{}")
    (d / ".hidden").mkdir()
    (d / ".hidden" / "c.npz").write_bytes(b"")
    out = d / "out"
    keypoints_file(out / "a" / "a.npz")          # outputs of an earlier run inside the input folder
    got = discover_items([str(d)], out)
    assert [p.relative_to(d).as_posix() for p in got] == ["a.npz", "b.json", "clip.mp4", "frames", "openpose"]
    # @list.txt: one path per line relative to the list, comments and blank lines ignored, each item once
    lst = tmp_path / "lists" / "items.txt"
    lst.parent.mkdir()
    lst.write_text("# my items\n../data/a.npz\n\n../data/frames\n" + str(d / "a.npz") + "\n")
    got = discover_items([f"@{lst}", str(d / "clip.mp4")], out)
    assert got == [(d / "a.npz").resolve(), (d / "frames").resolve(), (d / "clip.mp4").resolve()]
    lst.write_text("../data/a.npz\n../data/missing.npz\n")
    with pytest.raises(InputError, match=r"line 2: .*missing\.npz: no such file"):
        discover_items([f"@{lst}"], out)
    with pytest.raises(InputError, match="no such list file"):
        discover_items([f"@{tmp_path / 'nope.txt'}"], out)
    with pytest.raises(InputError, match="is the output folder"):
        discover_items([str(out)], out)
    (tmp_path / "empty").mkdir()
    with pytest.raises(InputError, match="no videos, keypoint files"):
        discover_items([str(tmp_path / "empty")], out)


def test_assign_stems_unique_stable_and_reserved(tmp_path):
    paths = [tmp_path / "a" / "walk.npz", tmp_path / "b" / "walk.npz", tmp_path / "b" / "Walk.mp4",
             tmp_path / "c" / "b" / "walk.npz", tmp_path / "x" / "batch.jsonl.npz", tmp_path / "we ird$name.npz"]
    stems = [it.stem for it in assign_stems(paths)]
    assert stems == ["walk", "b_walk", "Walk-2", "walk-3", "x_batch.jsonl", "we_ird_name"]
    assert len({s.casefold() for s in stems}) == len(stems)
    # an input seen before keeps its folder, and its folder stays reserved for it
    known = {str(paths[1]): "walk"}
    again = assign_stems([paths[0], paths[1]], known)
    assert [it.stem for it in again] == ["a_walk", "walk"]


def test_batch_ledger_rerun_skip_retry_force(tmp_path):
    good = [keypoints_file(tmp_path / "in" / f"walk{k}.npz", seed=k) for k in range(3)]
    bad = tmp_path / "in" / "corrupt.npz"
    bad.write_bytes(b"this is not a zip archive")
    nobody = keypoints_file(tmp_path / "in" / "nobody.npz", person=False)
    out = tmp_path / "out"
    assert main(["batch", str(tmp_path / "in"), "-o", str(out), *KCS]) == 1
    recs = {Path(r["input"]).name: r for r in ledger(out)}
    assert len(ledger(out)) == 5 and set(recs) == {p.name for p in [*good, bad, nobody]}
    for p in good:
        r = recs[p.name]
        assert r["status"] == "ok" and r["error"] is None and r["frames"] == 30 and r["lifted"] == 30
        assert r["seconds"] > 0 and r["worker"].count(":") == 1 and r["attempts"] == 1
        assert r["options"]["method"] == "kcs" and set(r["outputs"]) >= {"npz", "json", "csv", "bvh", "viewer", "report"}
        assert all((out / v).is_file() for v in r["outputs"].values())
        assert load_monocap_npz(out / r["stem"] / f"{p.stem}.npz")["poses_3d"].shape == (30, 17, 3)
    assert recs["corrupt.npz"]["status"] == "failed" and "not a readable .npz" in recs["corrupt.npz"]["error"]
    assert recs["nobody.npz"]["status"] == "failed" and "no frame with a person" in recs["nobody.npz"]["error"]
    assert all("\n" not in (r["error"] or "") for r in recs.values())
    assert not (out / "corrupt").exists() and not [p for p in out.iterdir() if p.name.startswith(".")]

    # rerun: the done items are skipped, the failed ones tried again (and fail again)
    mtime = (out / "walk0" / "walk0.npz").stat().st_mtime_ns
    assert main(["batch", str(tmp_path / "in"), "-o", str(out), *KCS]) == 1
    second = ledger(out)[5:]
    assert sorted(r["status"] for r in second) == ["failed", "failed", "skipped", "skipped", "skipped"]
    assert (out / "walk0" / "walk0.npz").stat().st_mtime_ns == mtime
    skipped = next(r for r in second if r["status"] == "skipped")
    assert skipped["outputs"] == recs[Path(skipped["input"]).name]["outputs"]

    # the corrupt file repaired and the empty one left out (@list): exit 0, only the repaired item runs
    keypoints_file(bad, seed=7)
    lst = tmp_path / "list.txt"
    lst.write_text("\n".join(f"in/{p.name}" for p in [*good, bad]) + "\n")
    assert main(["batch", f"@{lst}", "-o", str(out), *KCS]) == 0
    third = {Path(r["input"]).name: r["status"] for r in ledger(out)[10:]}
    assert third == {"walk0.npz": "skipped", "walk1.npz": "skipped", "walk2.npz": "skipped", "corrupt.npz": "ok"}

    # a missing output makes its item run again; other options do too; --force redoes all
    (out / "walk1" / "walk1.csv").unlink()
    assert main(["batch", f"@{lst}", "-o", str(out), *KCS]) == 0
    fourth = {Path(r["input"]).name: r["status"] for r in ledger(out)[14:]}
    assert fourth["walk1.npz"] == "ok" and fourth["walk0.npz"] == "skipped"
    assert main(["batch", f"@{lst}", "-o", str(out), *KCS, "--force"]) == 0
    assert [r["status"] for r in ledger(out)[18:]] == ["ok"] * 4
    assert (out / "walk0" / "walk0.npz").stat().st_mtime_ns != mtime


def _rc(argv) -> int:
    try:
        return main(argv)
    except SystemExit as e:          # argparse's own errors
        return e.code


def test_batch_bad_arguments_exit_2(tmp_path, capsys):
    kp = keypoints_file(tmp_path / "a.npz")
    out = tmp_path / "out"
    main = _rc
    assert main(["batch", str(tmp_path / "missing.npz"), "-o", str(out), "-q"]) == 2
    assert main(["batch", str(kp), "-o", str(out), "--workers", "0"]) == 2
    assert main(["batch", str(kp), "-o", str(out), "--ray-address", "127.0.0.1:6379"]) == 2
    assert main(["batch", str(kp), "-o", str(kp)]) == 2                 # -o is a file
    assert main(["batch", str(kp), "-o", str(tmp_path / "no" / "such" / "dir")]) == 2
    assert main(["batch", str(kp), "-o", str(out), "--method", "kcs", "--basis", "walk"]) == 2
    assert main(["batch", str(kp), "-o", str(out), "--model", str(tmp_path / "nope.safetensors")]) == 2
    err = capsys.readouterr().err
    assert err.count("monocap: error:") + err.count("monocap batch: error:") == 7
    assert not out.exists()                    # nothing ran


def test_batch_refuses_a_second_batch_on_the_same_folder(tmp_path):
    (tmp_path / "out").mkdir()
    with Ledger(tmp_path / "out" / LEDGER_NAME):
        with pytest.raises(InputError, match="another monocap batch"):
            Ledger(tmp_path / "out" / LEDGER_NAME).open()


def test_ledger_torn_last_line_and_leftovers(tmp_path):
    path = tmp_path / LEDGER_NAME
    path.write_text(json.dumps({"input": "/x", "status": "ok"}) + "\n" + '{"input": "/y", "sta')
    with Ledger(path) as led:
        assert [r["input"] for r in led.read()] == ["/x"]
        led.append({"input": "/z", "status": "failed"})
    assert [r["input"] for r in Ledger(path).read()] == ["/x", "/z"]
    # a killed worker's temporary folder goes; a result caught between its two renames comes back
    (tmp_path / ".walk.batch-tmp-123").mkdir()
    (tmp_path / ".run.batch-old-55").mkdir()
    (tmp_path / ".run.batch-old-55" / "report.json").write_text("{}")
    clean_leftovers(tmp_path)
    assert sorted(p.name for p in tmp_path.iterdir()) == [LEDGER_NAME, "run"]
    assert not is_complete({"status": "ok", "options": _options(), "outputs": {"report": "run/report.json"}},
                           tmp_path, _options(method="repnet"))
    assert is_complete({"status": "ok", "options": _options(), "outputs": {"report": "run/report.json"}},
                       tmp_path, _options())


def test_one_item_gives_the_numbers_of_monocap_lift(tmp_path):
    """Default method (the auto lifter + refinement) and render: the same files and, with lift on one thread as
    every batch worker runs, the same numbers."""
    import torch
    from threadpoolctl import threadpool_limits
    kp = keypoints_file(tmp_path / "walk.npz", frames=20)
    assert main(["batch", str(kp), "-o", str(tmp_path / "b"), "-q", "--workers", "1"]) == 0
    n = torch.get_num_threads()
    try:
        torch.set_num_threads(1)
        with threadpool_limits(limits=1):
            assert main(["lift", str(kp), "-o", str(tmp_path / "l"), "-q"]) == 0
    finally:
        torch.set_num_threads(n)
    names = sorted(p.name for p in (tmp_path / "l").iterdir())
    assert sorted(p.name for p in (tmp_path / "b" / "walk").iterdir()) == names and "walk_render.mp4" in names
    a, b = np.load(tmp_path / "b" / "walk" / "walk.npz"), np.load(tmp_path / "l" / "walk.npz")
    assert np.array_equal(a["keypoints_2d"], b["keypoints_2d"])
    # the same numbers up to round-off (0.1 mm): the mirror average's second network pass can round
    # differently in the batch worker's fresh process, and the refinement carries it (measured: poses 1.0e-5 m, root depth 1.1e-4 of 3.9 m)
    for key in ("poses_3d", "root_trajectory"):
        assert np.allclose(a[key], b[key], rtol=1e-4, atol=1e-4), (key, np.abs(a[key] - b[key]).max())
    rep = json.loads((tmp_path / "b" / "walk" / "report.json").read_text())
    assert rep["outputs"]["npz"] == str(tmp_path / "b" / "walk" / "walk.npz")     # not the temporary folder






def test_local_worker_killed_mid_item_is_retried(tmp_path):
    inputs = [keypoints_file(tmp_path / "in" / n, seed=k) for k, n in enumerate(["a.npz", "victim.npz", "c.npz"])]
    out = tmp_path / "out"
    s = run_batch([str(p) for p in inputs], out, _options(), engine=LocalEngine(2, max_retries=1),
                  progress=False, fn=die_first_time)
    recs = {Path(r["input"]).name: r for r in s.records}
    assert [recs[n]["status"] for n in ("a.npz", "victim.npz", "c.npz")] == ["ok"] * 3
    assert recs["victim.npz"]["attempts"] == 2
    assert recs["victim.npz"]["worker"].split(":")[1] != (tmp_path / "in" / "victim.died").read_text()
    # an item that kills every worker it meets fails alone after 1 + max_retries attempts
    (tmp_path / "in" / "poison.npz").write_bytes(inputs[0].read_bytes())
    s = run_batch([str(tmp_path / "in" / "poison.npz"), str(inputs[0])], tmp_path / "out2", _options(),
                  engine=LocalEngine(1, max_retries=1), progress=False, fn=die_always)
    recs = {Path(r["input"]).name: r for r in s.records}
    assert recs["a.npz"]["status"] == "ok"
    assert recs["poison.npz"]["status"] == "failed" and recs["poison.npz"]["attempts"] == 2
    assert "worker process died (killed by SIGKILL) on each of 2 attempt(s)" in recs["poison.npz"]["error"]


def test_ray_missing_is_a_clear_error(monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)          # what `import ray` sees without the extra
    with pytest.raises(InputError, match=r"--engine ray needs Ray.*monocap\[cluster\]"):
        make_engine("ray")


@pytest.mark.skipif(__import__("importlib").util.find_spec("mediapipe") is None, reason="needs the detect extra")
def test_video_item_beside_keypoint_items(tmp_path, moving_clip):
    moving_clip(tmp_path / "in" / "clip.mp4", 6)
    keypoints_file(tmp_path / "in" / "walk.npz")
    out = tmp_path / "out"
    assert main(["batch", str(tmp_path / "in"), "-o", str(out), "--render", "none", "--workers", "2", "-q"]) == 0
    recs = {Path(r["input"]).name: r for r in ledger(out)}
    assert recs["clip.mp4"]["status"] == "ok" and recs["clip.mp4"]["frames"] == 6 and recs["clip.mp4"]["lifted"] == 6
    assert (out / "clip" / "clip_2d.npz").is_file() and recs["walk.npz"]["status"] == "ok"
