"""``OUTDIR/batch.jsonl``: the ledger of ``monocap batch``, and which items it says are done.

One JSON line per finished item, appended and fsynced as each item finishes (a crash loses nothing
already done); the last line of an input is its state.  Fields: ``input`` (absolute path), ``stem``,
``status`` (``ok`` | ``failed`` | ``skipped``), ``error`` (the one-line message or null), ``outputs``
(kind -> path relative to OUTDIR; an input with several people has ``person<N>_<kind>`` for each),
``people`` (only then: per tracked person its number, frames covered, frames detected and bridged,
frames lifted), ``frames``, ``lifted``, ``seconds`` (wall time in the worker), ``cpu_s`` (its CPU
time), ``worker`` (``host:pid``), ``attempts`` (null on Ray, which retries on its own), ``rss_mb``
(the worker's resident memory after the item), ``options`` (the lift options), ``finished`` (UTC).

Skip / retry (:func:`is_complete`): an item whose last line is ``ok``/``skipped`` with the same lift
options and whose outputs all exist is skipped; failed and unfinished items run again; ``--force``
redoes all.
"""
from __future__ import annotations

import json
import os
from pathlib import Path

from ..errors import InputError

__all__ = ["LEDGER_NAME", "Ledger", "is_complete"]

LEDGER_NAME = "batch.jsonl"


class Ledger:
    """``OUTDIR/batch.jsonl``: one JSON line per finished item, appended by the driver only.

    Each line is written with one ``write`` on an ``O_APPEND`` descriptor and fsynced, so a line is
    either there whole or not at all; a torn last line from a crash (power loss) is ignored on read
    and a newline is put after it before appending.  While open, the file holds an exclusive
    ``flock``: a second ``monocap batch`` on the same OUTDIR is refused.
    """

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)
        self._fd: int | None = None

    def read(self) -> list[dict]:
        try:
            text = self.path.read_text(encoding="utf-8", errors="replace")
        except FileNotFoundError:
            return []
        out = []
        for line in text.splitlines():
            try:
                rec = json.loads(line)
            except ValueError:
                continue
            if isinstance(rec, dict) and isinstance(rec.get("input"), str):
                out.append(rec)
        return out

    def latest(self) -> dict[str, dict]:
        """input -> its last record."""
        return {r["input"]: r for r in self.read()}

    def open(self) -> "Ledger":
        self._fd = os.open(self.path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o666)
        try:
            import fcntl
            fcntl.flock(self._fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except ImportError:            # pragma: no cover - not POSIX: no lock
            pass
        except OSError:
            os.close(self._fd)
            self._fd = None
            raise InputError(f"-o {self.path.parent}: another monocap batch is writing to this folder "
                             f"({LEDGER_NAME} is locked); wait for it or give another folder") from None
        size = os.fstat(self._fd).st_size
        if size:
            with open(self.path, "rb") as fh:
                fh.seek(size - 1)
                if fh.read(1) != b"\n":
                    os.write(self._fd, b"\n")
        return self

    def append(self, record: dict) -> None:
        if self._fd is None:
            raise RuntimeError(f"{self.path}: append to a ledger that is not open (use it in a with block)")
        line = json.dumps(record, ensure_ascii=False, default=str) + "\n"
        os.write(self._fd, line.encode("utf-8"))
        os.fsync(self._fd)

    def close(self) -> None:
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None

    def __enter__(self):
        return self.open()

    def __exit__(self, *exc):
        self.close()


def is_complete(record: dict | None, outdir: str | os.PathLike, options: dict) -> bool:
    """True when ``record`` (an item's last ledger line) says done with these ``options`` and every
    output it names (``report.json`` included) is still on disk."""
    if not record or record.get("status") not in ("ok", "skipped") or record.get("options") != options:
        return False
    outs = record.get("outputs") or {}
    return bool(outs) and "report" in outs and all((Path(outdir) / v).exists() for v in outs.values())
