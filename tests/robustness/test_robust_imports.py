"""Every public module imports first in a fresh interpreter; every --method runs through the CLI."""
from __future__ import annotations

import pkgutil
import subprocess
import sys

import pytest
from conftest import run_cli

import monocap
from monocap.registry import METHODS


def _modules() -> list[str]:
    return sorted(m.name for m in pkgutil.walk_packages(monocap.__path__, "monocap.")
                  if not any(part.startswith("_") for part in m.name.split(".")[1:]))


def test_there_are_modules_to_import():
    mods = _modules()
    assert "monocap.methods.pca.classify" in mods and "monocap.methods.kcs" in mods and len(mods) > 30


def test_every_module_imports_first_in_a_fresh_interpreter():
    """Two at a time (the machine has two cores); a module that needs an optional extra may say
    so with an ImportError naming the extra, anything else is a failure."""
    failures = []
    mods = _modules()
    for i in range(0, len(mods), 2):
        procs = [(m, subprocess.Popen([sys.executable, "-c", f"import {m}"], stderr=subprocess.PIPE, text=True))
                 for m in mods[i:i + 2]]
        for m, p in procs:
            _, err = p.communicate(timeout=120)
            if p.returncode:
                failures.append(f"{m}: {err.strip().splitlines()[-1] if err.strip() else p.returncode}")
    assert not failures, "\n".join(failures)


@pytest.mark.parametrize("method", sorted(METHODS))
def test_every_method_through_reconstruct(workdir, capsys, method):
    opts = ["--basis", "walk"] if method.startswith("pca") else []
    rc, err = run_cli(["reconstruct", "in.npz", "--method", method, "-o", f"{method}.npz", *opts], capsys)
    assert rc == 0, err
    from monocap.io.npz import load_monocap_npz
    d = load_monocap_npz(workdir / f"{method}.npz")
    assert d["poses_3d"].shape == (90, 17, 3)


@pytest.mark.parametrize("method", sorted(METHODS))
def test_every_method_through_demo(workdir, capsys, method):
    from monocap.cli import main
    capsys.readouterr()
    rc = main(["demo", "--method", method])
    out, err = capsys.readouterr()
    assert rc == 0, err
    assert f"{method} reconstruction" in out and "PA-MPJPE" in out
