"""``monocap bench all --check``: the quick report's numbers against the committed reference.

The reference is a JSON file beside the quick report (docs/RESULTS_quick.json beside
docs/RESULTS_quick.md), written by ``monocap bench all --quick``: every cell the check reads, keyed
``(section heading, benchmark, table title, row label#k, column)`` as
:func:`monocap.bench.report.report_cells` gives them.  Each number must lie within one unit of its
last printed digit or a relative tolerance per section (:data:`CHECK_REL_TOLERANCE`) of the
reference; the timing columns (seconds, frames or poses per second, MiB, "runtime") and free text
are not compared; the rows of :data:`CHECK_UNSTABLE_ROWS` only have to be finite numbers.  A number
that changed or a row that disappeared is a mismatch; new rows are listed but pass.
:func:`cells_from_markdown` reads the same keys from a report's markdown (to make a reference of a
report that has none: ``monocap bench all --reference-from REPORT.md``).
"""
from __future__ import annotations

import json
import re
from pathlib import Path

from .report import number

__all__ = ["CHECK_REL_TOLERANCE", "CHECK_REL_TOLERANCE_DEFAULT", "CHECK_UNSTABLE_ROWS", "cells_from_markdown",
           "checked_cells", "check_tolerance", "compare_cells", "read_reference", "reference_path",
           "write_reference"]

#: Columns that hold timings or free text: never compared by --check.
_UNCHECKED = re.compile(r"second|\bs per\b|per s\b|/s\b|\bms\b|ms per|MiB|\bMB\b|runtime|wall|time|\bnote|baselines",
                        re.IGNORECASE)


Key = tuple[str, str, str, str, str]


def cells_from_markdown(text: str) -> dict[Key, str]:
    """``{(section, benchmark, table title, row label#k, column): cell}`` of every table in a
    report's markdown (the "Runs" table included), the keys of :func:`monocap.bench.report.report_cells`."""
    out: dict[Key, str] = {}
    section = bench = ""
    lines = text.splitlines()
    i = 0
    while i < len(lines):
        line = lines[i]
        if line.startswith("## "):
            section, bench = line[3:].strip(), ""
            if section == "Summary":
                bench = "summary"
        elif line.startswith("### "):
            bench = line[4:].strip()
        title = line[5:].strip() if line.startswith("#### ") else ("" if line.startswith("|") else None)
        if title is not None:
            j = i + 1 if title else i
            while j < len(lines) and not lines[j].strip():
                j += 1
            body = []
            while j < len(lines) and lines[j].startswith("|"):
                body.append([c.strip() for c in lines[j].strip().strip("|").split("|")])
                j += 1
            if len(body) >= 2:
                header = body[0]
                seen: dict[str, int] = {}
                for r in body[2:]:
                    k = seen[r[0]] = seen.get(r[0], 0) + 1
                    for h, c in zip(header[1:], r[1:]):
                        out[(section, bench, title, f"{r[0]}#{k}", h)] = c
            i = max(j, i + 1)
            continue
        i += 1
    return out


#: ``--check``'s relative tolerance per report section (the first word of its ``## `` heading, e.g.
#: ``"Table 4.1:"``); :data:`CHECK_REL_TOLERANCE_DEFAULT` elsewhere.  On top of it every number may
#: differ by one unit in its last printed digit: a float that lands on the other side of a
#: rounding boundary (another BLAS build, another numpy) is not a change.  The iterative
#: solvers of Table 4.1 / 4.2 (IRLS, L-BFGS, alternations) stop on tolerances, so their last
#: digits can move with the linear-algebra library; networks run in float32.
#: Relative tolerance per section.  The iterative solvers (L-BFGS person fit, KCS) round differently
#: on another x86_64 CPU with the same numpy / scipy / OpenBLAS: the same commit moved three numbers of
#: the quick report by 0.20-0.22 % on a second machine (unseen 26 k=10 + person fit 14.85 -> 14.82,
#: 45 k=6 + person fit 23.32 -> 23.37 mm, scaling KCS 18.19 -> 18.23 mm), hence 5e-3 there.
CHECK_REL_TOLERANCE: dict[str, float] = {"Table 4.1:": 2e-3, "Table 4.2:": 2e-3, "Unseen people:": 5e-3, "Scaling:": 5e-3}
CHECK_REL_TOLERANCE_DEFAULT = 1e-3
#: Rows whose numbers ``--check`` requires to be present and finite but does not compare: Dai et
#: al. 2012 [17] on these inputs picks its corrective Gram matrix from a null space whose boundary
#: singular values are not separated (0.0099 | 0.0096 on the embedded walk), so round-off decides
#: the result: the same commit, numpy and scipy gave Table 4.1 jump 3.931 and 4.245 cm in two fresh
#: environments, Table 4.2 jump 82.93 and 77.36 mm, the scaling table 80.18 and 46.47 mm.
CHECK_UNSTABLE_ROWS = re.compile(r"Dai 2012|^dai#")


def _last_digit_unit(s: str) -> float:
    """One unit in the last printed digit of the number ``s`` (``"5.469"`` -> 0.001, ``"92"`` -> 1)."""
    body = s.strip().rstrip("%*")
    if "e" in body.lower():
        return 0.0
    return 10.0 ** -len(body.split(".", 1)[1]) if "." in body else 1.0


def check_tolerance(section: str, reference: str, extra: float = 0.0) -> float:
    """The allowed absolute difference of a reported number ``reference`` in ``section``:
    the largest of one unit in its last printed digit, the section's relative tolerance times the
    number, and ``extra`` (``--tolerance``)."""
    rel = next((v for k, v in CHECK_REL_TOLERANCE.items() if section.startswith(k)), CHECK_REL_TOLERANCE_DEFAULT)
    ref = number(reference)
    return max(_last_digit_unit(reference), rel * abs(ref) if ref is not None else 0.0, extra)


def checked_cells(cells: dict[Key, str]) -> dict[Key, str]:
    """The cells ``--check`` reads: every column but the timing / free-text ones, no "Runs" section."""
    return {k: v for k, v in cells.items() if not _UNCHECKED.search(k[4]) and k[0] != "Runs"}


def compare_cells(reference: dict[Key, str], new: dict[Key, str], tolerance: float = 0.0
                  ) -> tuple[list[str], list[str], int]:
    """``(mismatches, additions, numbers compared)`` between the reference's and a new report's
    cells (module docstring); each number within :func:`check_tolerance` (``tolerance`` =
    ``--tolerance``) of the reference."""
    ref, cur = checked_cells(reference), checked_cells(new)
    bad, added, compared = [], [], 0
    for key, v in ref.items():
        if number(v) is None:
            continue
        compared += 1
        where = " / ".join(k for k in key if k)
        if key not in cur:
            bad.append(f"missing: {where} (was {v})")
            continue
        if CHECK_UNSTABLE_ROWS.search(key[3]):
            if number(cur[key]) is None:
                bad.append(f"changed: {where}: reference {v}, now {cur[key]} (not a finite number)")
            continue
        allowed = check_tolerance(key[0], v, tolerance)
        now, was = number(cur[key]), number(v)
        if now is None or was is None or abs(now - was) > allowed * (1 + 1e-9):
            bad.append(f"changed: {where}: reference {v}, now {cur[key]} (allowed difference {allowed:.3g})")
    for key, v in cur.items():
        if key not in ref and number(v) is not None:
            added.append(f"new: {' / '.join(k for k in key if k)} = {v}")
    return bad, added, compared


def reference_path(report: Path) -> Path:
    """The JSON reference beside a report: RESULTS_quick.md -> RESULTS_quick.json."""
    return Path(report).with_suffix(".json")


def write_reference(path: Path, cells: dict[Key, str], report: str) -> Path:
    """Write the checked cells of a report (``report``: its file name, for the reader) to ``path``
    atomically, one cell a line, in report order."""
    from ..io.atomic import atomic_write
    rows = [json.dumps(list(k) + [v], ensure_ascii=False) for k, v in checked_cells(cells).items()]
    text = ("{\n" f'"about": {json.dumps(f"the numbers monocap bench all --check compares, from {report}")},\n'
            f'"key": {json.dumps(["section", "benchmark", "table", "row#k", "column", "cell"])},\n'
            '"cells": [\n' + ",\n".join(rows) + "\n]\n}\n")
    return atomic_write(path, lambda fh: fh.write(text), text=True)


def read_reference(path: Path) -> dict[Key, str]:
    """The cells of a reference written by :func:`write_reference`; ``ValueError`` naming the file when it is not one."""
    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
        return {tuple(c[:5]): c[5] for c in data["cells"]}
    except (ValueError, KeyError, TypeError, IndexError) as e:
        raise ValueError(f"{path}: not a monocap bench all reference ({type(e).__name__}: {e}); make it with "
                         f"`monocap bench all --quick` or --reference-from REPORT.md") from None
