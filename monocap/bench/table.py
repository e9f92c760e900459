"""The one table type of the benchmarks: what a benchmark prints and what ``bench all`` reports.

A benchmark builds a :class:`Table` (usually through :func:`monocap.bench.common.print_table`) and
prints it as a GitHub-markdown table under a ``### title`` heading; ``monocap bench all`` reads the
printed tables back (:func:`monocap.bench.report.parse_output`), places them in its report and
takes the numbers ``--check`` compares from them (:func:`monocap.bench.report.report_numbers`).
"""
from __future__ import annotations

import math
import sys
from dataclasses import dataclass, field
from typing import Sequence

__all__ = ["Table", "format_cell"]


def format_cell(v) -> str:
    """A table cell: floats with two decimals (NaN ``-``), anything else as ``str``."""
    if isinstance(v, float):
        return "-" if math.isnan(v) else f"{v:.2f}"
    return str(v)


@dataclass
class Table:
    """A markdown table: ``title``, ``header`` cells, ``rows`` of cells (strings, as printed) and
    the ``notes`` (lines of prose) that go after it."""

    title: str
    header: list[str]
    rows: list[list[str]]
    notes: list[str] = field(default_factory=list)

    @classmethod
    def of(cls, title: str, header: Sequence[str], rows: Sequence[Sequence], notes: Sequence[str] = ()) -> "Table":
        """A table of values, each cell formatted by :func:`format_cell`."""
        return cls(title, [str(h) for h in header], [[format_cell(c) for c in r] for r in rows], list(notes))

    def markdown(self, level: str | None = "###") -> str:
        """The table as markdown, under a ``level`` heading with its title (none for ``None``);
        columns padded to their widest cell, short rows padded with empty cells."""
        widths = [max([len(h)] + [len(r[i]) if i < len(r) else 0 for r in self.rows])
                  for i, h in enumerate(self.header)]
        lines = ([f"{level} {self.title}", ""] if level else [])
        lines += ["| " + " | ".join(h.ljust(w) for h, w in zip(self.header, widths)) + " |",
                  "|" + "|".join("-" * (w + 2) for w in widths) + "|"]
        lines += ["| " + " | ".join(c.ljust(w) for c, w in zip(r, widths)) + " |" for r in self.rows]
        return "\n".join(lines) + "\n"

    def print(self, file=None) -> str:
        """Print :meth:`markdown` and then the notes (a blank line after each block); returns the table's text."""
        text = self.markdown()
        out = file or sys.stdout
        print(text, file=out, flush=True)
        if self.notes:
            print("\n".join(self.notes) + "\n", file=out, flush=True)
        return text
