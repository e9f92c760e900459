"""One ``monocap batch`` run, whatever the engine: discover the items, skip those done, run the
others on the engine, and write each record to the ledger as it comes (:func:`run_batch`)."""
from __future__ import annotations

import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Sequence

from .folders import clean_leftovers
from .items import Item, assign_stems, discover_items, is_keypoint_input
from .ledger import LEDGER_NAME, Ledger, is_complete
from .worker import process_item

__all__ = ["BatchSummary", "run_batch"]


@dataclass
class BatchSummary:
    outdir: Path
    records: list          # this run's records, in the order they finished
    wall_s: float
    engine: str

    def count(self, status: str) -> int:
        return sum(r["status"] == status for r in self.records)

    @property
    def failed(self) -> int:
        return self.count("failed")


def run_batch(inputs: Sequence[str | os.PathLike], outdir: str | os.PathLike, options: dict, *, engine,
              force: bool = False, progress: bool = True, fn: Callable = process_item,
              on_record: Callable[[dict], None] | None = None) -> BatchSummary:
    """Lift every item of ``inputs`` into ``outdir`` with ``engine``; see the module doc.

    ``options``: :func:`lift_options`; ``fn``: the per-item function (default :func:`process_item`;
    a wrapper of it for instrumentation); ``on_record``: called with each ledger record as written.
    """
    t0 = time.perf_counter()
    out = Path(outdir).absolute()
    paths = discover_items(inputs, out)
    out.mkdir(parents=True, exist_ok=True)
    records: list[dict] = []
    ledger = Ledger(out / LEDGER_NAME)
    with ledger:
        clean_leftovers(out)
        prev = ledger.latest()
        items = assign_stems(paths, {k: r["stem"] for k, r in prev.items() if isinstance(r.get("stem"), str)})
        todo: list[Item] = []
        skip: list[dict] = []
        for it in items:
            r = prev.get(it.input)
            if not force and r is not None and is_complete(r, out, options):
                skip.append(r)
            else:
                todo.append(it)
        bar = _progress_bar(len(items), progress)

        def write(rec: dict, attempts: int | None) -> None:
            rec = {**rec, "attempts": attempts, "options": options,
                   "finished": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}
            ledger.append(rec)
            records.append(rec)
            if on_record is not None:
                on_record(rec)
            if bar is not None:
                if rec["status"] == "failed":
                    bar.write(f"failed: {rec['input']}: {rec['error']}", file=sys.stderr)
                bar.update(1)

        for r in skip:
            write({k: r.get(k) for k in ("input", "stem", "outputs", "frames", "lifted")}
                  | {"status": "skipped", "error": None, "seconds": 0.0, "cpu_s": 0.0, "worker": None, "rss_mb": None}
                  | ({"people": r["people"]} if r.get("people") else {}), 0)
        if todo:
            job = {"outdir": str(out), "lift": options,
                   "needs_detector": any(not is_keypoint_input(Path(it.input)) for it in todo)}
            try:
                engine.start(job, fn, n_items=len(todo))
                engine.run(todo, write)
            except BaseException:        # Ctrl-C, SIGTERM: stop the workers now (what is done is in the ledger)
                engine.close(graceful=False)
                raise
            engine.close()
        if bar is not None:
            bar.close()
    return BatchSummary(out, records, time.perf_counter() - t0, engine.describe())


def _progress_bar(total: int, on: bool):
    if not on:
        return None
    from tqdm import tqdm
    return tqdm(total=total, desc="batch", unit="item", file=sys.stderr, dynamic_ncols=True)
