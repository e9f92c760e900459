"""``monocap batch --engine ray`` against a real local Ray instance (the ``cluster`` extra; skipped
without it): a corrupt input among good ones, the same numbers as the local pool, the rerun / skip
path, and a worker process killed mid-item whose item still completes."""
from __future__ import annotations

import json
import os
import signal
import sys
from pathlib import Path

import numpy as np
import pytest

ray = pytest.importorskip("ray")

from monocap.batch import LEDGER_NAME, process_item, run_batch  # noqa: E402
from monocap.batch_ray import RayEngine  # noqa: E402
from monocap.cli import main  # noqa: E402
from monocap.data import demo_walk  # noqa: E402
from monocap.io.npz import save_monocap_npz  # noqa: E402
from monocap.simulate import simulate_observations  # noqa: E402

ARGS = ["--method", "kcs", "--render", "none", "--workers", "2", "-q"]


@pytest.fixture(scope="module", autouse=True)
def local_ray():
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    # the test's own per-item function travels by value (Ray's workers do not import this test module)
    ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])
    yield
    ray.shutdown()


def _keypoints(path: Path, seed: int = 0, frames: int = 30) -> Path:
    P, sk = demo_walk()
    obs = simulate_observations(P[:frames], sk, seed=seed)
    path.parent.mkdir(parents=True, exist_ok=True)
    save_monocap_npz(path, keypoints_2d=obs.keypoints_2d, confidence=obs.confidence, skeleton=sk, fps=30)
    return path


def _ledger(out: Path) -> list[dict]:
    return [json.loads(line) for line in (out / LEDGER_NAME).read_text().splitlines()]


def test_ray_batch_corrupt_item_rerun_and_same_numbers_as_local(tmp_path):
    for k in range(3):
        _keypoints(tmp_path / "in" / f"walk{k}.npz", seed=k)
    (tmp_path / "in" / "corrupt.npz").write_bytes(b"\x00" * 100)
    out = tmp_path / "ray"
    assert main(["batch", str(tmp_path / "in"), "-o", str(out), "--engine", "ray", *ARGS]) == 1
    recs = {Path(r["input"]).name: r for r in _ledger(out)}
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
    _keypoints(tmp_path / "in" / "corrupt.npz", seed=9)
    assert main(["batch", str(tmp_path / "in"), "-o", str(out), "--engine", "ray", *ARGS]) == 0
    second = {Path(r["input"]).name: r["status"] for r in _ledger(out)[4:]}
    assert second == {"walk0.npz": "skipped", "walk1.npz": "skipped", "walk2.npz": "skipped", "corrupt.npz": "ok"}


def _die_first_time(item: dict, job: dict) -> dict:
    """Kills its own worker process (SIGKILL) the first time it sees the 'victim' item, mid-item."""
    marker = Path(item["input"]).with_suffix(".died")
    if "victim" in item["input"] and not marker.exists():
        marker.write_text(str(os.getpid()))
        os.kill(os.getpid(), signal.SIGKILL)
    return process_item(item, job)


def test_ray_worker_killed_mid_item_is_retried_and_completes(tmp_path):
    inputs = [_keypoints(tmp_path / "in" / n, seed=k) for k, n in enumerate(["a.npz", "victim.npz", "c.npz"])]
    opts = {"method": "kcs", "model": None, "basis": None, "mode": "auto", "refine": "auto", "fit_2d": "auto",
            "focal": None, "fps": None, "render": "none", "tracking": "auto"}
    s = run_batch([str(p) for p in inputs], tmp_path / "out", opts, engine=RayEngine(workers=2, max_retries=2),
                  progress=False, fn=_die_first_time)
    recs = {Path(r["input"]).name: r for r in s.records}
    assert [recs[n]["status"] for n in ("a.npz", "victim.npz", "c.npz")] == ["ok"] * 3
    killed = (tmp_path / "in" / "victim.died").read_text()
    assert recs["victim.npz"]["worker"].split(":")[1] != killed      # finished by a new worker process
    assert (tmp_path / "out" / "victim" / "victim.npz").is_file()
    assert not [p for p in (tmp_path / "out").iterdir() if p.name.startswith(".")]


def _die_always(item: dict, job: dict) -> dict:
    if "poison" in item["input"]:
        os.kill(os.getpid(), signal.SIGKILL)
    return process_item(item, job)


def test_ray_item_that_kills_every_worker_fails_alone(tmp_path):
    good = _keypoints(tmp_path / "in" / "good.npz")
    poison = _keypoints(tmp_path / "in" / "poison.npz")
    opts = {"method": "kcs", "model": None, "basis": None, "mode": "auto", "refine": "auto", "fit_2d": "auto",
            "focal": None, "fps": None, "render": "none", "tracking": "auto"}
    s = run_batch([str(poison), str(good)], tmp_path / "out", opts, engine=RayEngine(workers=1, max_retries=1),
                  progress=False, fn=_die_always)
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
    kp = _keypoints(tmp_path / "in" / "walk.npz")
    opts = {"method": "kcs", "model": None, "basis": None, "mode": "auto", "refine": "auto", "fit_2d": "auto",
            "focal": None, "fps": None, "render": "none", "tracking": "auto"}
    s = run_batch([str(kp)], tmp_path / "out", opts, engine=RayEngine(workers=1), progress=False, fn=_with_niceness)
    assert [r["status"] for r in s.records] == ["ok"] and s.records[0]["nice"] == 0
    assert not ray.is_initialized()
