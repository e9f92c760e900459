"""mypy over the files of pyproject.toml [tool.mypy] (the strict core and the modules checked with
the default flags), as .ci/run does; skips where mypy is not installed (it is in the test extra)."""
from __future__ import annotations

import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _config() -> dict:
    if sys.version_info >= (3, 11):
        import tomllib
    else:                                   # pragma: no cover - Python 3.10
        tomllib = pytest.importorskip("tomli")
    return tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["tool"]["mypy"]


def test_strict_modules_are_checked():
    """Every module of the strict override is among the checked files (else its strictness is dead
    configuration), and the override really sets the strict flags."""
    cfg = _config()
    files = cfg["files"]
    strict = [o for o in cfg["overrides"] if o.get("disallow_untyped_defs")]
    assert len(strict) == 1
    for mod in strict[0]["module"]:
        if mod.endswith(".*"):              # a package and its modules: its folder is listed
            path = mod[:-2].replace(".", "/") + "/"
            assert (ROOT / path / "__init__.py").is_file(), path
        else:
            path = mod.replace(".", "/") + ".py"
            assert (ROOT / path).is_file(), path
        assert path in files or any(f.endswith("/") and path.startswith(f) for f in files), path
    assert "strict" not in strict[0]        # would switch strict on for every module (python/mypy#11401)


def test_mypy_clean(tmp_path, monkeypatch):
    api = pytest.importorskip("mypy.api")
    monkeypatch.chdir(ROOT)                 # the configured files are relative to the repository root
    stdout, stderr, status = api.run(["--config-file", str(ROOT / "pyproject.toml"),
                                      "--cache-dir", str(tmp_path / "mypy_cache")])
    assert status == 0, stdout + stderr
