"""One batch worker process and one item, the same on every engine.

* **workers** (:func:`init_worker`): one BLAS / torch thread each (N workers use N cores, and every
  engine computes the same numbers), the RepNet model and the BlazePose library loaded once.
* **one item** (:func:`process_item`): :func:`monocap.pipeline.run_lift` into a hidden temporary
  folder that replaces ``OUTDIR/<stem>/`` only when complete (:mod:`monocap.batch.folders`); any
  error becomes the item's one-line message (:func:`one_line_error`) and the others go on.
"""
from __future__ import annotations

import json
import logging
import os
import shutil
import socket
import sys
import time
from pathlib import Path

from ..errors import InputError
from ..methods.base import THREAD_VARS as _THREAD_VARS
from .folders import move_into_place, temporary_folder
from .options import run_lift_kwargs

__all__ = ["worker_id", "rss_mb", "init_worker", "one_line_error", "process_item", "failed_record"]


def worker_id() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"


def rss_mb() -> float | None:
    """This process's resident memory (VmRSS, MB; Linux), else None."""
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("VmRSS:"):
                    return round(int(line.split()[1]) / 1024, 1)
    except OSError:
        pass
    return None


_WORKER_STATE: dict = {}


def _set_torch_threads() -> None:
    torch = sys.modules.get("torch")
    if torch is not None:
        torch.set_num_threads(1)


def _warm_up(opts: dict) -> None:
    """Lift an 8-frame synthetic walk with the job's options: whatever model the method uses is
    loaded (and cached per process, :func:`monocap.lifters.load_lifter`) and every module imported."""
    from ..data import demo_walk
    from ..io.keypoints import Keypoints2D
    from ..lifting import lift_keypoints
    from ..simulate import simulate_observations
    P, sk = demo_walk()
    obs = simulate_observations(P[:8], sk, seed=0)
    kp = Keypoints2D(obs.keypoints_2d, obs.confidence, [f"{t:06d}" for t in range(8)], {}, "warm-up", "h36m17",
                     skeleton="h36m17")
    kw = run_lift_kwargs(opts)
    lift_keypoints(kp, kw["method"], model=kw["model"], refine=kw["refine"], method_options=kw["method_options"])


def init_worker(job: dict) -> None:
    """Once per worker process: one BLAS and one torch thread (N workers use N cores and every engine
    computes the same numbers), and the models loaded so that no item pays for them.  A model that
    cannot be loaded is not an error here: each item then fails with the message."""
    from threadpoolctl import threadpool_limits
    os.environ.update({k: "1" for k in _THREAD_VARS})       # read by torch when it is imported
    _WORKER_STATE["limits"] = threadpool_limits(limits=1)      # kept for the process's life
    # an item's notes (render skipped, ...) are in its report.json and its failure in the ledger: the
    # console is the parent's, with its progress bar and summary
    logging.getLogger("monocap").setLevel(logging.ERROR)
    _set_torch_threads()
    try:
        _warm_up(job["lift"])
    except Exception:                        # a bad --model, --method blazepose (needs images): per item
        pass
    _set_torch_threads()
    if job.get("needs_detector"):
        from ..detect import BlazePoseDetector, detector_available
        if detector_available():
            try:                             # MediaPipe's libraries and graph set-up (~1.5 s), once
                BlazePoseDetector(tracking=True).close()
            except Exception:
                pass


def one_line_error(e: BaseException) -> str:
    """The message ``monocap`` would print for ``e``, on one line."""
    if isinstance(e, (InputError, ValueError, KeyError)):
        msg = e.args[0] if e.args else type(e).__name__
        text = str(msg)
    elif isinstance(e, OSError):
        where = " -> ".join(str(f) for f in (e.filename, e.filename2) if f is not None)
        text = (e.strerror or str(e) or type(e).__name__) + (f" ({where})" if where else "")
    elif isinstance(e, MemoryError):
        text = "out of memory; use a shorter input or a machine with more memory"
    else:
        text = f"internal error: {type(e).__name__}: {e} (a bug: please report it with the input)"
    text = " ".join(text.split("\n")[0].split()) if text.strip() else type(e).__name__
    return text


def process_item(item: dict, job: dict) -> dict:
    """Lift one item (``{"input", "stem"}``) into ``job["outdir"]/<stem>/``; never raises for a bad
    item: returns its ledger record (``status`` ``ok`` or ``failed`` with the one-line ``error``)."""
    from ..io.atomic import atomic_write
    from ..pipeline import run_lift
    t0, c0 = time.perf_counter(), time.process_time()
    outdir = Path(job["outdir"])
    inp, stem = Path(item["input"]), item["stem"]
    final = outdir / stem
    tmp = temporary_folder(outdir, stem)
    rec = {"input": item["input"], "stem": stem, "status": "failed", "error": None, "outputs": {}, "frames": None,
           "lifted": None}
    try:
        if not inp.exists():
            raise InputError(f"{inp}: not found on {socket.gethostname()} (on a cluster the inputs and -o must be "
                             f"on a file system every node mounts at the same path)")
        shutil.rmtree(tmp, ignore_errors=True)
        rep = run_lift(str(inp), tmp, **run_lift_kwargs(job["lift"]), progress=False, log=lambda m: None)
        # the report names the files where they will be, not in the temporary folder
        rep["outputs"] = {k: str(final / Path(v).relative_to(tmp)) for k, v in rep["outputs"].items()}
        tracks = (rep.get("people") or {}).get("tracks") or []
        for tr in tracks:
            tr["outputs"] = {k: str(final / Path(v).relative_to(tmp)) for k, v in tr.get("outputs", {}).items()}
        atomic_write(tmp / "report.json", lambda fh: json.dump(rep, fh, indent=1, default=float), text=True)
        move_into_place(tmp, final)
        outs = {k: str(Path(v).relative_to(outdir)) for k, v in rep["outputs"].items()}
        outs["report"] = f"{stem}/report.json"
        rec.update(status="ok", outputs=outs, frames=rep["frames"], lifted=rep["lifted"])
        if len(tracks) > 1:
            rec["people"] = [{k: tr.get(k) for k in ("person", "first_frame", "last_frame", "frames_detected",
                                                     "frames_bridged", "lifted", "error")} for tr in tracks]
    except Exception as e:          # a bad item fails alone (KeyboardInterrupt, Terminated still stop)
        rec["error"] = one_line_error(e)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    rec.update(seconds=round(time.perf_counter() - t0, 4), cpu_s=round(time.process_time() - c0, 4),
               worker=worker_id(), rss_mb=rss_mb())
    return rec


def failed_record(item: dict, error: str, worker: str | None = None) -> dict:
    return {"input": item["input"], "stem": item["stem"], "status": "failed", "error": error, "outputs": {},
            "frames": None, "lifted": None, "seconds": None, "cpu_s": None, "worker": worker, "rss_mb": None}
