"""What the local and the Ray batch tests share: keypoint inputs, the ledger, and workers that die.

The dying workers are module-level functions (a worker process, local or Ray, imports them by name).
"""
from __future__ import annotations

import json
import os
import signal
from pathlib import Path

import numpy as np

from monocap.batch import LEDGER_NAME, process_item
from monocap.data import demo_walk
from monocap.io.npz import save_monocap_npz
from monocap.simulate import simulate_observations


def keypoints_file(path: Path, seed: int = 0, frames: int = 30, person: bool = True) -> Path:
    """A monocap npz of the demo walk's first ``frames`` through camera path ``seed`` (no one in it
    when not ``person``: every confidence 0)."""
    P, sk = demo_walk()
    obs = simulate_observations(P[:frames], sk, seed=seed)
    conf = obs.confidence if person else np.zeros_like(obs.confidence)
    path.parent.mkdir(parents=True, exist_ok=True)
    save_monocap_npz(path, keypoints_2d=obs.keypoints_2d, confidence=conf, skeleton=sk, fps=30)
    return path


def ledger(out: Path) -> list[dict]:
    return [json.loads(line) for line in (out / LEDGER_NAME).read_text().splitlines()]


def die_first_time(item: dict, job: dict) -> dict:
    """Kills its own worker process (SIGKILL) the first time it sees a 'victim' item, mid-item."""
    marker = Path(item["input"]).with_suffix(".died")
    if "victim" in item["input"] and not marker.exists():
        marker.write_text(str(os.getpid()))
        os.kill(os.getpid(), signal.SIGKILL)
    return process_item(item, job)


def die_always(item: dict, job: dict) -> dict:
    """Kills its worker every time it sees a 'poison' item."""
    if "poison" in item["input"]:
        os.kill(os.getpid(), signal.SIGKILL)
    return process_item(item, job)
