"""monocap's console messages: everything a command tells the user goes through the ``monocap``
logger (``logging.getLogger("monocap")`` and its children, e.g. ``monocap.pipeline``).

The command line (:func:`configure`) shows them on one handler: INFO -- what a command reports
(its summary, the outputs it wrote) -- on stdout as the bare message; DEBUG, WARNING and ERROR on
stderr as ``monocap: warning: ...``.  ``-q`` shows warnings only (and no progress bars), the
default adds INFO, ``-v`` adds DEBUG (among it what MediaPipe's native code prints, which
:func:`native_stderr_to_log` takes off the console).  A program that imports monocap configures
logging as it likes; without a handler Python prints warnings only.
"""
from __future__ import annotations

import contextlib
import logging
import os
import re
import sys
import tempfile
from collections.abc import Iterator

__all__ = ["LOGGER", "configure", "verbosity_level", "native_stderr_to_log"]

LOGGER = logging.getLogger("monocap")


class _ConsoleHandler(logging.Handler):
    """INFO to stdout, everything else to stderr with ``monocap: <level>:``; the streams are looked
    up at every record, so that a redirected ``sys.stdout`` (pytest's capsys, contextlib) is honoured."""

    def emit(self, record: logging.LogRecord) -> None:
        try:
            msg = self.format(record)
            if record.levelno == logging.INFO:
                sys.stdout.write(msg + "\n")
                sys.stdout.flush()
            else:
                sys.stderr.write(f"monocap: {record.levelname.lower()}: {msg}\n")
                sys.stderr.flush()
        except BrokenPipeError:
            raise
        except Exception:       # pragma: no cover - logging's own convention
            self.handleError(record)


def verbosity_level(quiet: bool = False, verbose: bool = False) -> int:
    """The logging level of ``-q`` (WARNING), the default (INFO) and ``-v`` (DEBUG; wins over -q)."""
    return logging.DEBUG if verbose else (logging.WARNING if quiet else logging.INFO)


def configure(level: int = logging.INFO) -> None:
    """Show the ``monocap`` logger's records of ``level`` and above on the console (idempotent)."""
    if not any(isinstance(h, _ConsoleHandler) for h in LOGGER.handlers):
        LOGGER.addHandler(_ConsoleHandler())
    LOGGER.setLevel(level)


_NATIVE_ERROR = re.compile(r"^[EF]\d{4} ")          # absl / glog: E0000 ... (error), F0000 ... (fatal)


@contextlib.contextmanager
def native_stderr_to_log(logger: logging.Logger, source: str) -> Iterator[None]:
    """Take what native libraries write straight to file descriptor 2 during the block (MediaPipe's
    absl / TFLite start-up lines, which no Python setting silences) off the console: each line goes
    to ``logger``, as a warning when it is an absl/glog error (``E...``/``F...``), else as debug."""
    try:
        sys.stderr.flush()
    except (OSError, ValueError):       # pragma: no cover - a closed stderr
        pass
    try:
        saved = os.dup(2)
    except OSError:                     # pragma: no cover - no fd 2 (a daemon): nothing to capture
        yield
        return
    with tempfile.TemporaryFile() as tmp:
        os.dup2(tmp.fileno(), 2)
        try:
            yield
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            tmp.seek(0)
            text = tmp.read().decode("utf-8", errors="replace")
            for line in text.splitlines():
                if line.strip():
                    level = logging.WARNING if _NATIVE_ERROR.match(line) else logging.DEBUG
                    logger.log(level, f"{source}: {line.strip()}")
