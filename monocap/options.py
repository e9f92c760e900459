"""A method's user-facing options as data, and the range-checked value types they use.

A method declares the keyword arguments a user may set once, as a frozen dataclass beside it
(:class:`~monocap.methods.kcs.KCSOptions` next to :func:`~monocap.methods.kcs.reconstruct_kcs`): a
field is one keyword argument, its default the function's default (tests/test_options.py holds
them equal), its :func:`option` metadata the help text, the flag where it is not ``--<name>`` and
the type that checks a value given on the command line.  :func:`add_method_options` turns the
dataclasses of several methods into argparse flags (one flag per name, its help saying which
methods take it), :func:`method_kwargs` parsed arguments back into one method's keyword arguments.

The number types (:func:`number` and the common ranges) refuse a meaningless value
(``--lam -1``, ``--gamma inf``) before any work, with a message naming the accepted range and the
value given; :mod:`monocap.cliargs` hands them on to every ``monocap`` command.  This module sits
below the methods and the command line and imports neither.

Example:
    >>> import argparse, dataclasses
    >>> @dataclasses.dataclass(frozen=True)
    ... class Opts:
    ...     lam: float = option(0.05, "weight", type=non_negative)
    >>> p = argparse.ArgumentParser()
    >>> add_method_options(p, {"m": Opts})
    >>> method_kwargs(p.parse_args(["--lam", "2"]), "m", Opts)
    {'lam': 2.0}
"""
from __future__ import annotations

import argparse
import dataclasses
import math
from collections.abc import Callable, Mapping
from typing import Any

from .errors import InputError

__all__ = ["number", "positive", "non_negative", "fraction", "unit_interval", "count", "non_negative_count", "option",
           "flag_of", "add_method_options", "method_kwargs"]


def number(kind: type = float, *, lo: float | None = None, hi: float | None = None, lo_open: bool = False,
           hi_open: bool = False) -> Callable[[str], Any]:
    """An argparse ``type``: a finite ``kind`` (``float`` or ``int``) in the range ``lo .. hi``
    (``lo_open`` / ``hi_open``: the bound itself is excluded); ``None`` = unbounded."""
    if lo is not None and hi is not None:
        rng = f"in {'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}"
    elif lo is not None:
        rng = f"{'>' if lo_open else '>='} {lo:g}"
    elif hi is not None:
        rng = f"{'<' if hi_open else '<='} {hi:g}"
    else:
        rng = "finite"
    what = "an integer" if kind is int else "a number"

    def parse(text: str) -> Any:
        try:
            v = kind(text)
        except (TypeError, ValueError):
            raise argparse.ArgumentTypeError(f"must be {what} {rng}, got {text!r}") from None
        if not math.isfinite(v) or (lo is not None and (v < lo or (lo_open and v == lo))) or \
                (hi is not None and (v > hi or (hi_open and v == hi))):
            raise argparse.ArgumentTypeError(f"must be {what} {rng}, got {text!r}")
        return v

    parse.__name__ = f"{kind.__name__} {rng}"      # argparse names the type in some messages
    return parse


#: common ranges
positive = number(float, lo=0, lo_open=True)
non_negative = number(float, lo=0)
fraction = number(float, lo=0, hi=1, hi_open=True)
unit_interval = number(float, lo=0, hi=1)
count = number(int, lo=1)
non_negative_count = number(int, lo=0)


def option(default: Any = dataclasses.MISSING, help: str = "", *, flag: str | None = None,
           type: Callable[[str], Any] | None = None, choices: tuple[str, ...] | None = None) -> Any:
    """A dataclass field that is a method option: ``default`` (the function's; none = required),
    ``help`` (what it does, without the default, which the flag's help adds), ``flag`` (default
    ``--<name>``; a ``bool`` option whose default is True is switched off by its flag, e.g.
    ``--no-bone-step``), ``type`` (an argparse type such as :data:`non_negative`), ``choices``."""
    return dataclasses.field(default=default, metadata={"help": help, "flag": flag, "type": type,
                                                        "choices": choices})


def flag_of(f: dataclasses.Field[Any]) -> str:
    """The command-line flag of option field ``f``."""
    return f.metadata.get("flag") or "--" + f.name.replace("_", "-")


def _dest(f: dataclasses.Field[Any]) -> str:
    return flag_of(f)[2:].replace("-", "_")


def _default_text(f: dataclasses.Field[Any]) -> str:
    d = f.default
    if d is dataclasses.MISSING or d is None or isinstance(d, bool):
        return ""
    return f" (default {d:g})" if isinstance(d, (int, float)) else f" (default {d})"


def add_method_options(parser: argparse.ArgumentParser, options: Mapping[str, type]) -> None:
    """Add the flags of the option dataclasses ``options`` (method name -> dataclass) to ``parser``,
    in order of first appearance.  Methods that share a field share its flag, whose help names them:
    ``kcs, pca: camera flip regulariser, Eq. 4.12 (default 0)``, one part per different help or
    default.  Every flag defaults to None (or False), so that :func:`method_kwargs` passes only
    what the user gave and the function's own defaults apply to the rest."""
    takers: dict[str, list[tuple[str, dataclasses.Field[Any]]]] = {}
    for method, cls in options.items():
        for f in dataclasses.fields(cls):
            takers.setdefault(flag_of(f), []).append((method, f))
    for flag, fs in takers.items():
        f = fs[0][1]
        kind = {(type(g.default) if isinstance(g.default, bool) else None, g.metadata["type"],
                 g.metadata["choices"]) for _, g in fs}
        if len(kind) > 1:
            raise TypeError(f"{flag} is declared with different types by {', '.join(m for m, _ in fs)}")
        parts: dict[str, list[str]] = {}        # the help of one group of methods -> those methods
        for method, g in fs:
            parts.setdefault(g.metadata["help"] + _default_text(g), []).append(method)
        text = "; ".join(f"{', '.join(ms)}: {h}" for h, ms in parts.items())
        if isinstance(f.default, bool):
            parser.add_argument(flag, dest=_dest(f), action="store_true", help=text)
        else:
            parser.add_argument(flag, dest=_dest(f), type=f.metadata["type"], choices=f.metadata["choices"],
                                help=text)


def method_kwargs(args: argparse.Namespace, method: str, cls: type | None) -> dict[str, Any]:
    """The keyword arguments of ``method`` (option dataclass ``cls``; None: it takes none) that
    the parsed ``args`` give; an :class:`InputError` where a required option is missing."""
    kw: dict[str, Any] = {}
    for f in dataclasses.fields(cls) if cls is not None else ():
        v = getattr(args, _dest(f), None)
        if isinstance(f.default, bool):
            if v:
                kw[f.name] = not f.default
        elif v is not None:
            kw[f.name] = v
        elif f.default is dataclasses.MISSING:
            raise InputError(f"--method {method} needs {flag_of(f)}")
    return kw
