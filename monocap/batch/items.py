"""The items of ``monocap batch``'s inputs, and the output folder of each.

* **items** (:func:`discover_items`): a file is one item; a folder contributes every video, keypoint
  file (``.json``, ``.npz``) and image folder at or below it (a folder of images is one item, a
  folder of OpenPose ``*_keypoints.json`` one keypoint item); ``@list.txt`` names one path per line
  (relative to the list's folder; ``#`` comments).  Hidden entries and OUTDIR itself are skipped.
* **output folders** (:func:`assign_stems`): ``OUTDIR/<stem>/`` per item, the input's stem made
  unique (``walk``, ``subjectB_walk``, ``walk-3``); an input seen in an earlier run keeps its folder.
"""
from __future__ import annotations

import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

from ..errors import InputError
from .ledger import LEDGER_NAME

__all__ = ["Item", "discover_items", "assign_stems", "is_keypoint_input"]

_KEYPOINT_SUFFIXES = {".json", ".npz"}


def _media_suffixes():
    from ..io.media import IMAGE_EXTENSIONS, VIDEO_EXTENSIONS
    return IMAGE_EXTENSIONS, VIDEO_EXTENSIONS


@dataclass(frozen=True)
class Item:
    """One unit of work: ``input`` (absolute path of a file or folder) -> ``OUTDIR/<stem>/``."""

    input: str
    stem: str

    def as_dict(self) -> dict:
        return {"input": self.input, "stem": self.stem}


def _inside(p: Path, folder: Path) -> bool:
    return p == folder or folder in p.parents


def _read_list(path: Path) -> list[tuple[Path, str]]:
    """The paths of an ``@list.txt`` (one a line, relative to the list's folder), each with where it was named."""
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except FileNotFoundError:
        raise InputError(f"@{path}: no such list file") from None
    except UnicodeDecodeError:
        raise InputError(f"@{path}: not a UTF-8 text file (one path per line)") from None
    out = []
    for k, line in enumerate(lines, 1):
        s = line.strip()
        if s and not s.startswith("#"):
            p = Path(s).expanduser()
            out.append((p if p.is_absolute() else path.parent / p, f"@{path} line {k}"))
    return out


def _scan_folder(root: Path, outdir: Path) -> list[Path]:
    """Items at or below ``root``: videos, keypoint files, folders of images, OpenPose folders."""
    images, videos = _media_suffixes()
    found = []
    for dirpath, dirnames, filenames in os.walk(root):
        d = Path(dirpath)
        dirnames[:] = sorted(n for n in dirnames if not n.startswith(".") and not _inside((d / n).resolve(), outdir))
        files = sorted(f for f in filenames if not f.startswith("."))
        has_images = any(Path(f).suffix.lower() in images for f in files)
        openpose = {f for f in files if f.lower().endswith("_keypoints.json")}
        if has_images or openpose:
            found.append(d)           # frames (or OpenPose's per-frame files) of one sequence: one item
        for f in files:
            ext = Path(f).suffix.lower()
            if ext in videos or ext == ".npz" or (ext == ".json" and f not in openpose):
                found.append(d / f)
    return found


def discover_items(inputs: Sequence[str | os.PathLike], outdir: str | os.PathLike) -> list[Path]:
    """The items of ``inputs`` (files, folders, ``@list.txt``) as absolute paths, in order, each once.

    Raises:
        InputError: a path that does not exist (naming the list line it came from), a folder without
            any item, OUTDIR given as an input, or no items at all.
    """
    out_dir = Path(outdir).resolve()
    found, seen = [], set()
    for arg in inputs:
        arg = str(arg)
        named = _read_list(Path(arg[1:]).expanduser()) if arg.startswith("@") else [(Path(arg).expanduser(), None)]
        for p, line in named:
            where = f"{line}: {p}" if line else str(p)
            if not p.exists():
                raise InputError(f"{where}: no such file or folder")
            rp = p.resolve()
            if rp == out_dir:
                raise InputError(f"{where}: is the output folder; give the inputs and -o separately")
            if p.is_dir():
                sub = _scan_folder(rp, out_dir)
                if not sub:
                    raise InputError(f"{where}: no videos, keypoint files (.json, .npz) or images in this folder "
                                     f"or below")
            else:
                sub = [rp]
            for q in sub:
                if q not in seen:
                    seen.add(q)
                    found.append(q)
    if not found:
        raise InputError("no inputs given (files, folders or @list.txt)")
    return found


def _safe_name(name: str) -> str:
    s = re.sub(r"[^\w.\-]+", "_", name).strip("._")[:100]
    return s or "item"


def assign_stems(paths: Sequence[Path], known: dict[str, str] | None = None) -> list[Item]:
    """One unique output folder name per path (case-insensitively unique, so that it also holds on
    case-insensitive file systems).  ``known``: input -> stem of earlier runs, kept (and reserved)."""
    known = dict(known or {})
    taken = {s.casefold() for s in known.values()} | {LEDGER_NAME}
    items = []
    for p in paths:
        p = Path(p)
        stem = known.get(str(p))
        if stem is None:
            base = _safe_name(p.name if p.is_dir() else p.stem)
            parent = _safe_name(p.parent.name) if p.parent.name else None
            cands = [base] + ([f"{parent}_{base}"] if parent else [])
            stem = next((c for c in cands if c.casefold() not in taken), None)
            k = 2
            while stem is None:
                if f"{base}-{k}".casefold() not in taken:
                    stem = f"{base}-{k}"
                k += 1
            taken.add(stem.casefold())
            known[str(p)] = stem
        items.append(Item(str(p), stem))
    return items


def is_keypoint_input(path: Path) -> bool:
    if path.is_file():
        return path.suffix.lower() in _KEYPOINT_SUFFIXES
    images, _ = _media_suffixes()
    return not any(q.suffix.lower() in images for q in path.iterdir())
