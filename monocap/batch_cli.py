"""``monocap batch`` on the command line, and the choice of engine: the local pool of
:mod:`monocap.batch` or Ray (:mod:`monocap.batch_ray`).  Kept apart from both so that the engines
import the per-item code of :mod:`monocap.batch.worker` and nothing imports back."""
from __future__ import annotations

import logging

from .batch import LEDGER_NAME, LocalEngine, lift_options, run_batch
from .cliargs import add_lift_options, check_output, count, non_negative_count
from .errors import InputError

__all__ = ["make_engine", "add_batch_parser", "cmd_batch"]

log = logging.getLogger("monocap.batch")


def make_engine(name: str, *, workers: int | None = None, address: str | None = None, max_retries: int = 2):
    """``local`` (:class:`LocalEngine`) or ``ray`` (:class:`monocap.batch_ray.RayEngine`, needs Ray)."""
    if name == "local":
        if address:
            raise InputError("--ray-address applies to --engine ray only")
        return LocalEngine(workers, max_retries)
    if name == "ray":
        from .batch_ray import RayEngine
        return RayEngine(address=address, workers=workers, max_retries=max_retries)
    raise InputError(f"--engine must be local or ray, got {name!r}")



def add_batch_parser(sub) -> None:
    """``monocap batch``: its own options, then every ``monocap lift`` option."""
    p = sub.add_parser("batch", help="`monocap lift` over many inputs (files, folders, @list.txt) on a local "
                                     "process pool or a Ray cluster; resumable")
    p.add_argument("input", nargs="+", help="files, folders (each video, keypoint file, monocap npz and folder of "
                                            "images below is one item) or @list.txt (one path per line)")
    p.add_argument("-o", "--output", required=True, help="output folder: OUTDIR/<item>/ per item and "
                                                         "OUTDIR/batch.jsonl, one line per item")
    p.add_argument("--engine", choices=["local", "ray"], default="local",
                   help="local: a process pool on this machine (default); ray: a Ray cluster (pip install "
                        "'monocap[cluster]')")
    p.add_argument("--ray-address", help="Ray cluster address (default: $RAY_ADDRESS, else a local Ray instance)")
    p.add_argument("--workers", type=count, help="parallel workers (default: the CPU count, with ray the "
                                                 "cluster's CPUs)")
    p.add_argument("--max-retries", type=non_negative_count, default=2,
                   help="retries of an item whose worker process dies (default 2; a bad input fails at once)")
    p.add_argument("--force", action="store_true", help="redo every item, also those already done")
    add_lift_options(p)


def cmd_batch(args) -> int:
    """Exit status: 0 when every item is ok or skipped, 1 when any failed (2 for bad arguments, raised
    as InputError before any item runs)."""
    check_output(args.output, folder=True)
    options = lift_options(args)
    engine = make_engine(args.engine, workers=args.workers, address=args.ray_address, max_retries=args.max_retries)
    s = run_batch(args.input, args.output, options, engine=engine, force=args.force, progress=not args.quiet)
    ok, skipped, failed = s.count("ok"), s.count("skipped"), s.failed
    frames = sum(r["frames"] or 0 for r in s.records if r["status"] == "ok")
    log.info(f"{len(s.records)} item(s): {ok} ok, {skipped} skipped, {failed} failed; {frames} frame(s) lifted in "
             f"{s.wall_s:.1f} s ({s.engine}); ledger {s.outdir / LEDGER_NAME}")
    for r in [r for r in s.records if r["status"] == "failed"][:5]:
        log.warning(f"failed: {r['input']}: {r['error']}")
    if failed > 5:
        log.warning(f"... and {failed - 5} more failed (all in {LEDGER_NAME})")
    return 1 if failed else 0
