"""``monocap batch --engine ray`` against a real local Ray instance (the ``cluster`` extra; skipped
without it): a corrupt input among good ones, the same numbers as the local pool, the rerun / skip
path, and a worker process killed mid-item whose item still completes."""
from __future__ import annotations

import os
import sys
from pathlib import Path

import numpy as np
import pytest

ray = pytest.importorskip("ray")

import batch_items  # noqa: E402
from batch_items import die_always, die_first_time, keypoints_file, ledger  # noqa: E402
from monocap.batch import process_item, run_batch  # noqa: E402
from monocap.batch_ray import RayEngine  # noqa: E402
from monocap.cli import main  # noqa: E402

ARGS = ["--method", "kcs", "--render", "none", "--workers", "2", "-q"]


@pytest.fixture(scope="module", autouse=True)
def local_ray():
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    # the tests' per-item functions travel by value (Ray's workers do not import the test modules)
    ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])
    ray.cloudpickle.register_pickle_by_value(batch_items)
    yield
    ray.shutdown()






def test_ray_batch_corrupt_item_rerun_and_same_numbers_as_local(tmp_path):
    for k in range(3):
        keypoints_file(tmp_path / "in" / f"walk{k}.npz", seed=k)
    (tmp_path / "in" / "corrupt.npz").write_bytes(b"\x00" * 100)
    out = tmp_path / "ray"
    assert main(["batch", str(tmp_path / "in"), "-o", str(out), "--engine", "ray", *ARGS]) == 1
    recs = {Path(r["input"]).name: r for r in ledger(out)}
    assert {n: r["status"] for n, r in recs.items()} == {"walk0.npz": "ok", "walk1.npz": "ok", "walk2.npz": "ok",
                                                         "corrupt.npz": "failed"}
    assert "not a readable .npz" in recs["corrupt.npz"]["error"]
    assert len({r["worker"] for r in recs.values()}) == 2          # two actors shared the items
    assert ray.is_initialized()                                     # an instance it did not start is left running

    # the local pool computes the same numbers
    assert main(["batch", str(tmp_path / "in"), "-o", str(tmp_path / "local"), *ARGS]) == 1
    for k in range(3):
        a = np.load(out / f"walk{k}" / f"walk{k}.npz")["poses_3d"]
        b = np.load(tmp_path / "local" / f"walk{k}" / f"walk{k}.npz")["poses_3d"]
        assert np.array_equal(a, b)

    # rerun: done items skipped, the corrupt one retried; repaired, it completes and the batch is ok
    keypoints_file(tmp_path / "in" / "corrupt.npz", seed=9)
    assert main(["batch", str(tmp_path / "in"), "-o", str(out), "--engine", "ray", *ARGS]) == 0
    second = {Path(r["input"]).name: r["status"] for r in ledger(out)[4:]}
    assert second == {"walk0.npz": "skipped", "walk1.npz": "skipped", "walk2.npz": "skipped", "corrupt.npz": "ok"}




def test_ray_worker_killed_mid_item_is_retried_and_completes(tmp_path):
    inputs = [keypoints_file(tmp_path / "in" / n, seed=k) for k, n in enumerate(["a.npz", "victim.npz", "c.npz"])]
    opts = {"method": "kcs", "model": None, "basis": None, "mode": "auto", "refine": "auto", "fit_2d": "auto",
            "focal": None, "fps": None, "render": "none", "tracking": "auto"}
    s = run_batch([str(p) for p in inputs], tmp_path / "out", opts, engine=RayEngine(workers=2, max_retries=2),
                  progress=False, fn=die_first_time)
    recs = {Path(r["input"]).name: r for r in s.records}
    assert [recs[n]["status"] for n in ("a.npz", "victim.npz", "c.npz")] == ["ok"] * 3
    killed = (tmp_path / "in" / "victim.died").read_text()
    assert recs["victim.npz"]["worker"].split(":")[1] != killed      # finished by a new worker process
    assert (tmp_path / "out" / "victim" / "victim.npz").is_file()
    assert not [p for p in (tmp_path / "out").iterdir() if p.name.startswith(".")]




def test_ray_item_that_kills_every_worker_fails_alone(tmp_path):
    good = keypoints_file(tmp_path / "in" / "good.npz")
    poison = keypoints_file(tmp_path / "in" / "poison.npz")
    opts = {"method": "kcs", "model": None, "basis": None, "mode": "auto", "refine": "auto", "fit_2d": "auto",
            "focal": None, "fps": None, "render": "none", "tracking": "auto"}
    s = run_batch([str(poison), str(good)], tmp_path / "out", opts, engine=RayEngine(workers=1, max_retries=1),
                  progress=False, fn=die_always)
    recs = {Path(r["input"]).name: r for r in s.records}
    assert recs["poison.npz"]["status"] == "failed" and "worker process died on each of 2 attempt(s)" in \
        recs["poison.npz"]["error"]
    assert recs["good.npz"]["status"] == "ok"             # on the restarted worker


def _with_niceness(item: dict, job: dict) -> dict:
    return {**process_item(item, job), "nice": os.nice(0)}


def test_ray_engine_starts_and_stops_its_own_instance(tmp_path):
    """Without a running instance the engine starts a local one (workers at nice 0, like the local
    pool, not Ray's 15) and shuts it down again.  Last in the module: it ends the module's instance."""
    ray.shutdown()
    kp = keypoints_file(tmp_path / "in" / "walk.npz")
    opts = {"method": "kcs", "model": None, "basis": None, "mode": "auto", "refine": "auto", "fit_2d": "auto",
            "focal": None, "fps": None, "render": "none", "tracking": "auto"}
    s = run_batch([str(kp)], tmp_path / "out", opts, engine=RayEngine(workers=1), progress=False, fn=_with_niceness)
    assert [r["status"] for r in s.records] == ["ok"] and s.records[0]["nice"] == 0
    assert not ray.is_initialized()
