"""``monocap batch INPUT... -o OUTDIR``: ``monocap lift`` over many inputs, on a local process pool
(``--engine local``, the default) or a Ray cluster (``--engine ray``, :mod:`monocap.batch_ray`).

The engine-independent part lives here:

* **items** (:func:`discover_items`): a file is one item; a folder contributes every video, keypoint
  file (``.json``, ``.npz``) and image folder at or below it (a folder of images is one item, a
  folder of OpenPose ``*_keypoints.json`` one keypoint item); ``@list.txt`` names one path per line
  (relative to the list's folder; ``#`` comments).  Hidden entries and OUTDIR itself are skipped.
* **output folders** (:func:`assign_stems`): ``OUTDIR/<stem>/`` per item, the input's stem made
  unique (``walk``, ``subjectB_walk``, ``walk-3``); an input seen in an earlier run keeps its folder.
* **the ledger** ``OUTDIR/batch.jsonl`` (:class:`Ledger`): one JSON line per finished item, appended
  and fsynced as each item finishes (a crash loses nothing already done); the last line of an input
  is its state.  Fields: ``input`` (absolute path), ``stem``, ``status`` (``ok`` | ``failed`` |
  ``skipped``), ``error`` (the one-line message or null), ``outputs`` (kind -> path relative to
  OUTDIR; an input with several people has ``person<N>_<kind>`` for each), ``people`` (only then: per
  tracked person its number, frames covered, frames detected and bridged, frames lifted), ``frames``,
  ``lifted``, ``seconds`` (wall time in the worker), ``cpu_s`` (its CPU time),
  ``worker`` (``host:pid``), ``attempts`` (null on Ray, which retries on its own), ``rss_mb`` (the
  worker's resident memory after the item), ``options`` (the lift options), ``finished`` (UTC).
* **skip / retry**: an item whose last line is ``ok``/``skipped`` with the same lift options and
  whose outputs all exist is skipped; failed and unfinished items run again; ``--force`` redoes all.
* **one item** (:func:`process_item`): :func:`monocap.pipeline.run_lift` into a hidden temporary
  folder that replaces ``OUTDIR/<stem>/`` only when complete (a crash or a failure never leaves half
  a result or destroys an old one); any error becomes the item's one-line message and the others
  go on.  A worker process that dies (killed, segfault) has its item retried on a fresh worker up to
  ``max_retries`` times.
* **workers** (:func:`init_worker`): one BLAS / torch thread each (N workers use N cores, and every
  engine computes the same numbers), the RepNet model and the BlazePose library loaded once.

Engines have ``start(job, fn)`` (workers up and warm), ``run(items, on_record)`` and ``close()``.
"""
from __future__ import annotations

import json
import logging
import os
import re
import shutil
import signal
import socket
import sys
import time
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Sequence

from .cliargs import check_lift_options, filter_spec
from .errors import InputError, Terminated
from .methods.base import THREAD_VARS as _THREAD_VARS
from .methods.base import single_thread_environment

__all__ = ["Item", "Ledger", "LocalEngine", "BatchSummary", "discover_items", "assign_stems", "lift_options",
           "is_complete", "init_worker", "process_item", "run_batch",
           "LEDGER_NAME"]

log = logging.getLogger(__name__)
LEDGER_NAME = "batch.jsonl"
_KEYPOINT_SUFFIXES = {".json", ".npz"}
_TMP_TAG, _OLD_TAG = ".batch-tmp-", ".batch-old-"


def _media_suffixes():
    from .io.media import IMAGE_EXTENSIONS, VIDEO_EXTENSIONS
    return IMAGE_EXTENSIONS, VIDEO_EXTENSIONS


# ----------------------------------------------------------------------------------------------- items

@dataclass(frozen=True)
class Item:
    """One unit of work: ``input`` (absolute path of a file or folder) -> ``OUTDIR/<stem>/``."""

    input: str
    stem: str

    def as_dict(self) -> dict:
        return {"input": self.input, "stem": self.stem}


def _inside(p: Path, folder: Path) -> bool:
    return p == folder or folder in p.parents


def _read_list(path: Path) -> list[tuple[Path, str]]:
    """The paths of an ``@list.txt`` (one a line, relative to the list's folder), each with where it was named."""
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except FileNotFoundError:
        raise InputError(f"@{path}: no such list file") from None
    except UnicodeDecodeError:
        raise InputError(f"@{path}: not a UTF-8 text file (one path per line)") from None
    out = []
    for k, line in enumerate(lines, 1):
        s = line.strip()
        if s and not s.startswith("#"):
            p = Path(s).expanduser()
            out.append((p if p.is_absolute() else path.parent / p, f"@{path} line {k}"))
    return out


def _scan_folder(root: Path, outdir: Path) -> list[Path]:
    """Items at or below ``root``: videos, keypoint files, folders of images, OpenPose folders."""
    images, videos = _media_suffixes()
    found = []
    for dirpath, dirnames, filenames in os.walk(root):
        d = Path(dirpath)
        dirnames[:] = sorted(n for n in dirnames if not n.startswith(".") and not _inside((d / n).resolve(), outdir))
        files = sorted(f for f in filenames if not f.startswith("."))
        has_images = any(Path(f).suffix.lower() in images for f in files)
        openpose = {f for f in files if f.lower().endswith("_keypoints.json")}
        if has_images or openpose:
            found.append(d)           # frames (or OpenPose's per-frame files) of one sequence: one item
        for f in files:
            ext = Path(f).suffix.lower()
            if ext in videos or ext == ".npz" or (ext == ".json" and f not in openpose):
                found.append(d / f)
    return found


def discover_items(inputs: Sequence[str | os.PathLike], outdir: str | os.PathLike) -> list[Path]:
    """The items of ``inputs`` (files, folders, ``@list.txt``) as absolute paths, in order, each once.

    Raises:
        InputError: a path that does not exist (naming the list line it came from), a folder without
            any item, OUTDIR given as an input, or no items at all.
    """
    out_dir = Path(outdir).resolve()
    found, seen = [], set()
    for arg in inputs:
        arg = str(arg)
        named = _read_list(Path(arg[1:]).expanduser()) if arg.startswith("@") else [(Path(arg).expanduser(), None)]
        for p, line in named:
            where = f"{line}: {p}" if line else str(p)
            if not p.exists():
                raise InputError(f"{where}: no such file or folder")
            rp = p.resolve()
            if rp == out_dir:
                raise InputError(f"{where}: is the output folder; give the inputs and -o separately")
            if p.is_dir():
                sub = _scan_folder(rp, out_dir)
                if not sub:
                    raise InputError(f"{where}: no videos, keypoint files (.json, .npz) or images in this folder "
                                     f"or below")
            else:
                sub = [rp]
            for q in sub:
                if q not in seen:
                    seen.add(q)
                    found.append(q)
    if not found:
        raise InputError("no inputs given (files, folders or @list.txt)")
    return found


def _safe_name(name: str) -> str:
    s = re.sub(r"[^\w.\-]+", "_", name).strip("._")[:100]
    return s or "item"


def assign_stems(paths: Sequence[Path], known: dict[str, str] | None = None) -> list[Item]:
    """One unique output folder name per path (case-insensitively unique, so that it also holds on
    case-insensitive file systems).  ``known``: input -> stem of earlier runs, kept (and reserved)."""
    known = dict(known or {})
    taken = {s.casefold() for s in known.values()} | {LEDGER_NAME}
    items = []
    for p in paths:
        p = Path(p)
        stem = known.get(str(p))
        if stem is None:
            base = _safe_name(p.name if p.is_dir() else p.stem)
            parent = _safe_name(p.parent.name) if p.parent.name else None
            cands = [base] + ([f"{parent}_{base}"] if parent else [])
            stem = next((c for c in cands if c.casefold() not in taken), None)
            k = 2
            while stem is None:
                if f"{base}-{k}".casefold() not in taken:
                    stem = f"{base}-{k}"
                k += 1
            taken.add(stem.casefold())
            known[str(p)] = stem
        items.append(Item(str(p), stem))
    return items


def _is_keypoint_input(path: Path) -> bool:
    if path.is_file():
        return path.suffix.lower() in _KEYPOINT_SUFFIXES
    images, _ = _media_suffixes()
    return not any(q.suffix.lower() in images for q in path.iterdir())


# ---------------------------------------------------------------------------------------------- ledger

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


# --------------------------------------------------------------------------------------------- options

def lift_options(args) -> dict:
    """The ``monocap lift`` options of parsed ``args`` as a JSON-able dict (paths made absolute, so that
    every worker, on any node, reads the same file); the same checks as ``monocap lift``."""
    check_lift_options(args)
    model = basis = None
    if args.model:
        if not Path(args.model).is_file():
            raise InputError(f"--model {args.model}: no such file")
        model = str(Path(args.model).resolve())
    if args.basis:
        from .methods.pca.basis import SHIPPED_BASES
        if Path(args.basis).exists():
            basis = str(Path(args.basis).resolve())
        elif args.basis in SHIPPED_BASES:
            basis = args.basis
        else:
            raise InputError(f"--basis {args.basis!r}: no such file, and not a shipped basis "
                             f"({', '.join(SHIPPED_BASES)})")
    opts = {"method": args.method, "model": model, "basis": basis, "mode": args.mode, "refine": args.refine,
            "fit_2d": args.fit_2d, "focal": args.focal, "fps": args.fps, "render": args.render,
            "tracking": args.tracking, "people": args.people, "track_gap": args.track_gap, "track_min": args.track_min}
    if getattr(args, "formats", None):      # only when given: a ledger of the default outputs stays valid
        opts["formats"] = list(args.formats)
    spec = filter_spec(args)
    if spec is not None:        # only when set: the ledgers of runs without a filter stay valid
        opts["filter"] = {"name": spec.name, "on": spec.on, "params": dict(spec.params)}
    return opts


def _tri(v: str):
    return None if v == "auto" else v == "on"


def _run_lift_kwargs(opts: dict) -> dict:
    return {"method": opts["method"], "model": opts["model"],
            "method_options": {"basis": opts["basis"]} if opts["basis"] else {},
            "refine": _tri(opts["refine"]), "fit_2d": _tri(opts["fit_2d"]), "mode": opts["mode"],
            "focal": opts["focal"], "fps": opts["fps"], "render": opts["render"], "tracking": _tri(opts["tracking"]),
            "formats": opts.get("formats"),
            "people": opts.get("people", "auto"), "track_gap": opts.get("track_gap"), "track_min": opts.get("track_min"),
            "filter_spec": _filter_spec(opts.get("filter"))}


def _filter_spec(d: dict | None):
    if not d:
        return None
    from .filters import FilterSpec
    return FilterSpec(d["name"], d["on"], dict(d["params"]))


def is_complete(record: dict | None, outdir: str | os.PathLike, options: dict) -> bool:
    """True when ``record`` (an item's last ledger line) says done with these ``options`` and every
    output it names (``report.json`` included) is still on disk."""
    if not record or record.get("status") not in ("ok", "skipped") or record.get("options") != options:
        return False
    outs = record.get("outputs") or {}
    return bool(outs) and "report" in outs and all((Path(outdir) / v).exists() for v in outs.values())


# ---------------------------------------------------------------------------------------------- worker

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
    loaded (and cached per process, :func:`monocap.repnet.lift.load_lifter`) and every module imported."""
    from .data import demo_walk
    from .io.keypoints import Keypoints2D
    from .pipeline import lift_keypoints
    from .simulate import simulate_observations
    P, sk = demo_walk()
    obs = simulate_observations(P[:8], sk, seed=0)
    kp = Keypoints2D(obs.keypoints_2d, obs.confidence, [f"{t:06d}" for t in range(8)], {}, "warm-up", "h36m17",
                     skeleton="h36m17")
    kw = _run_lift_kwargs(opts)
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
        from .detect import BlazePoseDetector, detector_available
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


def _move_into_place(tmp: Path, final: Path) -> None:
    """Replace the folder ``final`` by the complete folder ``tmp``; the old one is kept until then."""
    if final.exists():
        old = final.with_name(f".{final.name}{_OLD_TAG}{os.getpid()}")
        shutil.rmtree(old, ignore_errors=True)
        os.replace(final, old)
        os.replace(tmp, final)
        shutil.rmtree(old, ignore_errors=True)
    else:
        os.replace(tmp, final)


def process_item(item: dict, job: dict) -> dict:
    """Lift one item (``{"input", "stem"}``) into ``job["outdir"]/<stem>/``; never raises for a bad
    item: returns its ledger record (``status`` ``ok`` or ``failed`` with the one-line ``error``)."""
    from .io.atomic import atomic_write
    from .pipeline import run_lift
    t0, c0 = time.perf_counter(), time.process_time()
    outdir = Path(job["outdir"])
    inp, stem = Path(item["input"]), item["stem"]
    final = outdir / stem
    tmp = outdir / f".{stem}{_TMP_TAG}{os.getpid()}"
    rec = {"input": item["input"], "stem": stem, "status": "failed", "error": None, "outputs": {}, "frames": None,
           "lifted": None}
    try:
        if not inp.exists():
            raise InputError(f"{inp}: not found on {socket.gethostname()} (on a cluster the inputs and -o must be "
                             f"on a file system every node mounts at the same path)")
        shutil.rmtree(tmp, ignore_errors=True)
        rep = run_lift(str(inp), tmp, **_run_lift_kwargs(job["lift"]), progress=False, log=lambda m: None)
        # the report names the files where they will be, not in the temporary folder
        rep["outputs"] = {k: str(final / Path(v).relative_to(tmp)) for k, v in rep["outputs"].items()}
        tracks = (rep.get("people") or {}).get("tracks") or []
        for tr in tracks:
            tr["outputs"] = {k: str(final / Path(v).relative_to(tmp)) for k, v in tr.get("outputs", {}).items()}
        atomic_write(tmp / "report.json", lambda fh: json.dump(rep, fh, indent=1, default=float), text=True)
        _move_into_place(tmp, final)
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


# --------------------------------------------------------------------------------------- local engine

def _raise_terminated(signum, frame):
    raise Terminated()


def _local_worker_main(conn, job: dict, fn: Callable) -> None:
    # Ctrl-C reaches the whole process group: the driver decides, and ends the workers with SIGTERM,
    # which unwinds (temporary folders removed) instead of killing
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _raise_terminated)
    try:
        init_worker(job)
        conn.send(("ready", worker_id()))
        while True:
            item = conn.recv()
            if item is None:
                break
            conn.send(("done", fn(item, job)))
    except (EOFError, BrokenPipeError, Terminated):
        pass


def _exit_reason(code: int | None) -> str:
    if code is not None and code < 0:
        try:
            return f"killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"killed by signal {-code}"
    return f"exit status {code}"


class _Proc:
    def __init__(self, process, conn):
        self.process, self.conn = process, conn
        self.item: dict | None = None
        self.ready = False
        self.id: str | None = None


class LocalEngine:
    """A process pool on this machine: ``workers`` spawned processes (default: the CPU count), each
    warmed once (:func:`init_worker`) and fed one item at a time.  A worker that dies is replaced, and
    its item retried on the new one up to ``max_retries`` times (then it fails with the reason)."""

    name = "local"

    def __init__(self, workers: int | None = None, max_retries: int = 2):
        self.workers = workers or os.cpu_count() or 1
        self.max_retries = max_retries
        self._procs: list[_Proc] = []
        self._job: dict | None = None
        self._fn: Callable | None = None

    def describe(self) -> str:
        return f"local process pool, {self.workers} worker(s)"

    def _spawn(self) -> _Proc:
        import multiprocessing as mp
        ctx = mp.get_context("spawn")
        parent, child = ctx.Pipe()
        with single_thread_environment():      # seen by the child before it imports numpy
            p = ctx.Process(target=_local_worker_main, args=(child, self._job, self._fn), daemon=True,
                            name="monocap-batch-worker")
            p.start()
        child.close()
        return _Proc(p, parent)

    def start(self, job: dict, fn: Callable = process_item, n_items: int | None = None) -> None:
        """Start ``min(workers, n_items)`` workers and wait until each has loaded its models."""
        from multiprocessing.connection import wait
        self._job, self._fn = job, fn
        n = min(self.workers, n_items) if n_items else self.workers
        self._procs = [self._spawn() for _ in range(max(n, 1))]
        waiting = list(self._procs)
        while waiting:
            ready = wait([w.conn for w in waiting] + [w.process.sentinel for w in waiting])
            for w in list(waiting):
                if w.conn in ready or w.process.sentinel in ready:
                    try:
                        _, w.id = w.conn.recv()
                        w.ready = True
                    except (EOFError, OSError):
                        w.process.join()
                        raise RuntimeError(f"a batch worker died while starting ({_exit_reason(w.process.exitcode)})")
                    waiting.remove(w)

    def run(self, items: Sequence[Item], on_record: Callable[[dict, int], None]) -> None:
        """Lift ``items``; ``on_record(record, attempts)`` is called in the driver as each one finishes."""
        from multiprocessing.connection import wait
        queue = deque(it.as_dict() for it in items)
        attempts: dict[str, int] = {}

        def feed(w: _Proc) -> None:
            while queue:
                it = queue.popleft()
                attempts[it["input"]] = attempts.get(it["input"], 0) + 1
                w.item = it
                try:
                    w.conn.send(it)
                    return
                except (BrokenPipeError, OSError):      # it died after its last item: not this item's fault
                    attempts[it["input"]] -= 1
                    queue.appendleft(it)
                    w.item = None
                    died(w)
                    return

        def died(w: _Proc) -> None:
            w.process.join()
            reason = _exit_reason(w.process.exitcode)
            it, w.item = w.item, None
            self._procs.remove(w)
            w.conn.close()
            if it is not None:
                if attempts[it["input"]] <= self.max_retries:
                    queue.appendleft(it)
                else:
                    on_record(failed_record(it, f"worker process died ({reason}) on each of {attempts[it['input']]} "
                                                f"attempt(s)", w.id), attempts[it["input"]])
            if queue:
                nw = self._spawn()
                self._procs.append(nw)
                feed(nw)

        for w in list(self._procs):
            feed(w)
        while any(w.item is not None for w in self._procs):
            busy = [w for w in self._procs if w.item is not None]
            ready = wait([w.conn for w in busy] + [w.process.sentinel for w in busy])
            for w in busy:
                if w.conn not in ready and w.process.sentinel not in ready:
                    continue
                try:
                    msg = w.conn.recv() if w.conn.poll() else None
                except (EOFError, OSError):
                    msg = None
                if msg is None:
                    died(w)
                    continue
                if msg[0] == "ready":          # a replacement worker finished loading
                    w.id, w.ready = msg[1], True
                    continue
                it, w.item = w.item, None
                on_record(msg[1], attempts[it["input"]])
                feed(w)

    def close(self, graceful: bool = True) -> None:
        """Stop the workers: after their current item (``graceful``), else at once (SIGTERM)."""
        for w in self._procs:
            try:
                w.conn.send(None)
            except (BrokenPipeError, OSError):
                pass
        deadline = time.monotonic() + (10 if graceful else 0)
        for w in self._procs:
            w.process.join(max(deadline - time.monotonic(), 0.1))
            if w.process.is_alive():
                w.process.terminate()           # SIGTERM: the worker unwinds and removes its temporary folder
                w.process.join(5)
            if w.process.is_alive():
                w.process.kill()
                w.process.join()
            w.conn.close()
        self._procs = []

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


# ----------------------------------------------------------------------------------------------- batch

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


def _clean_leftovers(outdir: Path) -> None:
    """Temporary folders of killed workers go; an old result caught between its two renames comes back."""
    for p in outdir.iterdir():
        if not p.name.startswith(".") or not p.is_dir():
            continue
        if _TMP_TAG in p.name:
            shutil.rmtree(p, ignore_errors=True)
        elif _OLD_TAG in p.name:
            final = outdir / p.name[1:].split(_OLD_TAG)[0]
            if not final.exists():
                os.replace(p, final)
            else:
                shutil.rmtree(p, ignore_errors=True)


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
        _clean_leftovers(out)
        prev = ledger.latest()
        items = assign_stems(paths, {k: r["stem"] for k, r in prev.items() if isinstance(r.get("stem"), str)})
        todo, skip = [], []
        for it in items:
            r = prev.get(it.input)
            if not force and is_complete(r, out, options):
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
                   "needs_detector": any(not _is_keypoint_input(Path(it.input)) for it in todo)}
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
