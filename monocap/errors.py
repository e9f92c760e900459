"""monocap's error types, at the bottom of the import graph so that every module can raise them.

* :class:`InputError` -- bad user input (a file, an array, an option); its message says what is
  wrong and what to do.  The CLI prints it as one line and exits with status 2.
* :class:`Terminated` -- raised by the CLI's SIGTERM handler, so that ``finally`` blocks (the
  atomic writers' clean-up of temporary files) run before the process exits.
"""
from __future__ import annotations

__all__ = ["InputError", "Terminated", "describe_value"]


class InputError(ValueError):
    """Bad user input (shape, NaN, missing joints, a bad option value, ...); the message says what to do."""


class Terminated(BaseException):
    """The process received SIGTERM (a BaseException, like KeyboardInterrupt: nothing catches it by accident)."""


def describe_value(value: object) -> str:
    """A JSON-like value described for an error message ("null", "the string 'x'", "a list of 3", ...)."""
    import numbers
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, numbers.Number):
        return f"the number {value!r}"
    if isinstance(value, str):
        return f"the string {value[:40]!r}"
    if isinstance(value, dict):
        return "an object"
    if hasattr(value, "__len__"):
        return f"a list of {len(value)}"
    return type(value).__name__
