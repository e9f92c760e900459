"""Where the shared (not redistributable) data sets live.

The data folder is never part of the package: Human3.6M and LSP are research-only and may not be
redistributed (../shared/data/h36m/README.md); the CMU files are free for all uses, but only small
excerpts are embedded (monocap/data).  Code and tests find the folder at run time and skip when
it is absent.
"""
from __future__ import annotations

import os
from pathlib import Path

__all__ = ["shared_data_dir"]

#: Environment variable that points at the shared data folder (the one holding ``h36m/``, ``cmu/``).
DATA_ENV = "MONOCAP_DATA"


def shared_data_dir() -> Path | None:
    """The shared data folder, or ``None`` when it is not available.

    Looks at ``$MONOCAP_DATA`` first; when that is unset, at ``<repo>/../shared/data`` relative to
    this file (``monocap/io/paths.py`` -> ``<repo>`` is two levels above ``monocap/io``).  A
    path that is not an existing directory gives ``None``, so callers (tests, benchmarks) can
    skip cleanly.
    """
    env = os.environ.get(DATA_ENV)
    if env:
        candidate = Path(env).expanduser()
    else:
        candidate = Path(__file__).resolve().parents[2] / ".." / "shared" / "data"
    candidate = candidate.resolve()
    return candidate if candidate.is_dir() else None
