"""Atomic file writes: write a temporary file next to the target, then rename it over the target.

``os.replace`` within one directory is atomic on POSIX and Windows, so a reader sees either the
complete old file or the complete new one, never half a file, and a writer that raises (or a
process that is killed) leaves any existing file untouched (STYLE.md, "Outputs are written to a
temporary file and renamed").
"""
from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import IO, Any, Callable

__all__ = ["atomic_write"]


def _default_mode(target: Path) -> int:
    """Permissions for the new file: keep the old file's, else what ``open()`` would give."""
    try:
        return target.stat().st_mode & 0o7777
    except FileNotFoundError:
        umask = os.umask(0)
        os.umask(umask)
        return 0o666 & ~umask


def atomic_write(path: str | os.PathLike, writer: Callable[[IO[Any]], Any], *, text: bool = False,
                 encoding: str = "utf-8") -> Path:
    """Create or replace ``path`` with what ``writer(file_object)`` writes, atomically.

    ``writer`` receives an open file object (binary, or text with ``text=True``) of a temporary
    file in the same directory as ``path``.  If it returns normally the data is flushed, fsynced
    and renamed over ``path``; if it raises, the temporary file is removed, ``path`` is left as it
    was and the exception propagates.  Writers get a file object rather than a file name because
    some writers change names (``np.savez`` appends ``.npz`` to a name without it).

    Args:
        path: the file to create or replace; its directory must exist.
        writer: called once with the open temporary file; its return value is ignored.
        text: open the temporary file in text mode (``encoding``) instead of binary.
    Returns:
        ``path`` as a :class:`~pathlib.Path`.

    Example:
        >>> import tempfile, pathlib
        >>> p = pathlib.Path(tempfile.mkdtemp()) / "hello.txt"
        >>> _ = atomic_write(p, lambda fh: fh.write("hi"), text=True)
        >>> p.read_text()
        'hi'
    """
    target = Path(path)
    directory = target.parent
    if not directory.is_dir():
        raise FileNotFoundError(f"cannot write {str(target)!r}: directory {str(directory)!r} does not exist")
    mode = _default_mode(target)
    fd, tmp_name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=directory)
    tmp = Path(tmp_name)
    try:
        with (os.fdopen(fd, "w", encoding=encoding) if text else os.fdopen(fd, "wb")) as fh:
            writer(fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, mode)
        os.replace(tmp, target)
    except BaseException:
        # BaseException: a KeyboardInterrupt mid-write must not leave the temporary file behind.
        try:
            tmp.unlink()
        except FileNotFoundError:
            pass
        raise
    _fsync_dir(directory)
    return target


def _fsync_dir(directory: Path) -> None:
    """Make the rename itself durable where the platform allows it (POSIX); best effort."""
    try:
        dfd = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(dfd)
    except OSError:
        pass
    finally:
        os.close(dfd)
