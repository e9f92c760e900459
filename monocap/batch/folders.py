"""An item's output folder, replaced whole: ``monocap batch`` lifts into a hidden temporary folder
that replaces ``OUTDIR/<stem>/`` only when complete, so that a crash or a failure never leaves half a
result or destroys an old one; what a killed worker left behind is cleaned up by the next run."""
from __future__ import annotations

import os
import shutil
from pathlib import Path

__all__ = ["temporary_folder", "move_into_place", "clean_leftovers"]

_TMP_TAG, _OLD_TAG = ".batch-tmp-", ".batch-old-"


def temporary_folder(outdir: Path, stem: str) -> Path:
    """Where this process lifts ``OUTDIR/<stem>/`` before :func:`move_into_place`."""
    return outdir / f".{stem}{_TMP_TAG}{os.getpid()}"


def move_into_place(tmp: Path, final: Path) -> None:
    """Replace the folder ``final`` by the complete folder ``tmp``; the old one is kept until then."""
    if final.exists():
        old = final.with_name(f".{final.name}{_OLD_TAG}{os.getpid()}")
        shutil.rmtree(old, ignore_errors=True)
        os.replace(final, old)
        os.replace(tmp, final)
        shutil.rmtree(old, ignore_errors=True)
    else:
        os.replace(tmp, final)


def clean_leftovers(outdir: Path) -> None:
    """Temporary folders of killed workers go; an old result caught between its two renames comes back."""
    for p in outdir.iterdir():
        if not p.name.startswith(".") or not p.is_dir():
            continue
        if _TMP_TAG in p.name:
            shutil.rmtree(p, ignore_errors=True)
        elif _OLD_TAG in p.name:
            final = outdir / p.name[1:].split(_OLD_TAG)[0]
            if not final.exists():
                os.replace(p, final)
            else:
                shutil.rmtree(p, ignore_errors=True)
