"""Shared pieces of the robustness suite: run the CLI in-process and check how it failed.

Every bad input must end in: exit status 2 (130 for Ctrl-C, 143 for SIGTERM), exactly one
non-empty stderr line that starts with ``monocap``, no traceback, and the working folder exactly
as before (no output, no temporary file, inputs unchanged, byte for byte).
"""
from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np
import pytest

from monocap.cli import main
from monocap.data import demo_walk
from monocap.io.npz import save_monocap_npz
from monocap.simulate import simulate_observations


def snapshot(folder: Path) -> dict[str, str]:
    """``{relative path: sha256}`` of every file below ``folder`` (hidden temporary files included)."""
    return {p.relative_to(folder).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def run_cli(argv, capsys) -> tuple[int, str]:
    """``(exit status, stderr)`` of ``monocap argv`` run in this process."""
    capsys.readouterr()
    try:
        rc = main([str(a) for a in argv])
    except SystemExit as e:              # argparse (OneLineParser) and the benchmarks exit directly
        rc = e.code if isinstance(e.code, int) else 1
    return rc, capsys.readouterr().err


def assert_clean_failure(argv, capsys, folder: Path, *, status: int = 2, contains: str | None = None) -> str:
    """Run ``argv``; assert it failed cleanly (module docstring) and return its one stderr line."""
    before = snapshot(folder)
    rc, err = run_cli(argv, capsys)
    lines = [line for line in err.splitlines() if line.strip()]
    assert "Traceback" not in err, err
    assert rc == status, f"exit {rc}, expected {status}: {err}"
    assert len(lines) == 1, f"expected one stderr line, got {len(lines)}:\n{err}"
    assert lines[0].startswith("monocap"), lines[0]
    assert snapshot(folder) == before, "files were written, changed or left behind"
    if contains is not None:
        assert contains.lower() in lines[0].lower(), lines[0]
    return lines[0]


@pytest.fixture()
def workdir(tmp_path, monkeypatch) -> Path:
    """A folder holding a valid 2D input ``in.npz`` (the embedded walk seen by a simulated camera)
    and its ground truth ``gt.npz``; the test runs inside it."""
    P, sk = demo_walk()
    obs = simulate_observations(P, sk, seed=2)
    save_monocap_npz(tmp_path / "in.npz", keypoints_2d=obs.keypoints_2d, confidence=obs.confidence, skeleton=sk,
                     fps=30.0)
    save_monocap_npz(tmp_path / "gt.npz", poses_3d=P, skeleton=sk, fps=30.0)
    monkeypatch.chdir(tmp_path)
    return tmp_path


@pytest.fixture()
def walk_2d() -> tuple[np.ndarray, np.ndarray]:
    P, sk = demo_walk()
    obs = simulate_observations(P, sk, seed=2)
    return obs.keypoints_2d, obs.confidence
