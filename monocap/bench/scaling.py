"""``monocap bench scaling``: runtime and peak memory of every registered method against sequence length.

Input: the embedded CMU walk 35_01 (90 frames, h36m17) tiled forwards and backwards to 10^2, 10^3
and 10^4 frames (:func:`tiled_walk`), seen by one simulated weak-perspective camera (seed 0,
PROTOCOLS.md path); every method of :data:`monocap.registry.METHODS` with its default options
(the pca methods with the shipped ``walk`` basis, repnet with the shipped model).  RepNet lifts
each frame on its own, so it is also timed against its batch size, 1 ... 4096.

Measurement (one fresh interpreter per measurement, ``python -m monocap.bench.scaling --child``):

* runtime: ``time.perf_counter`` around the one call, after a warm-up call on the first 100 frames
  in the same process (imports torch, loads the model / basis, fills caches), one BLAS / torch
  thread;
* memory: the peak resident set size (RSS, Linux ``VmHWM``) during the call minus the RSS just
  before it, in MiB.  The peak is reset with ``/proc/self/clear_refs`` right before the call, so the
  number is what the call itself added: numpy arrays, OpenBLAS / LAPACK work space and torch
  tensors alike, which ``tracemalloc`` would not see (it only follows Python's allocator, not
  torch's or BLAS's).  Where ``clear_refs`` cannot be written, ``ru_maxrss`` minus the pre-call
  RSS is used instead (a lower bound: 0 when the call stays below the import-time peak); the
  table says which.

A method whose extrapolated runtime or memory at the next size (from the two sizes before, at
least linear) exceeds ``--cap`` seconds or ``--cap-mib`` MiB is not run at that size; its row
says so (``--quick`` has no caps, so that its rows do not depend on the machine's speed).  Runtimes and memory
vary from run to run; the PA-MPJPE column is deterministic.
"""
from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from ..cliargs import OneLineParser, count, non_negative_count, positive
from .common import command_line, print_preamble, print_table

__all__ = ["BATCHES", "FRAMES", "batch_table", "measure", "plot_scaling", "print_scaling", "run", "scaling_table",
           "tiled_walk"]

FRAMES = (100, 1000, 10000)
BATCHES = tuple(2 ** k for k in range(13))            # 1 ... 4096
QUICK_FRAMES = (100, 1000)
QUICK_BATCHES = (1, 64, 4096)
#: Options a method needs beyond the observations (the pca methods need a basis).
METHOD_KWARGS = {"pca": {"basis": "walk"}, "pca-periodic": {"basis": "walk"}, "pca-auto": {"basis": "walk"}}
_THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


def tiled_walk(frames: int):
    """The embedded walk 35_01 ``(90, 17, 3)`` played forwards, backwards, forwards ... to
    ``frames`` frames: ``(poses (frames, 17, 3) metres Y up, h36m17 skeleton)``; the reversal keeps
    the motion continuous at every seam."""
    from ..data import demo_walk
    P, sk = demo_walk()
    reps = int(np.ceil(frames / len(P)))
    return np.concatenate([P if k % 2 == 0 else P[::-1] for k in range(reps)])[:frames], sk


def _status_kib(field: str) -> int | None:
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith(field + ":"):
                return int(line.split()[1])
    except OSError:
        pass
    return None


def _reset_peak() -> bool:
    try:
        with open("/proc/self/clear_refs", "w") as fh:
            fh.write("5")          # 5: reset the peak RSS (VmHWM) to the current RSS (Linux >= 4.0)
        return True
    except OSError:
        return False


def _child(spec: dict) -> dict:
    """One measurement in this (fresh) process; ``spec``: method, frames, seed, batch_size."""
    from ..metrics import pa_mpjpe
    from ..registry import METHODS
    from ..simulate import simulate_observations
    # torch (imported by repnet only) takes its thread count from OMP_NUM_THREADS, set by measure()
    name = spec["method"]
    fn = METHODS[name]
    kw = dict(METHOD_KWARGS.get(name, {}))
    if spec.get("batch_size"):
        kw["batch_size"] = spec["batch_size"]
    P, sk = tiled_walk(spec["frames"])
    obs = simulate_observations(P, sk, seed=spec["seed"])
    W, m = obs.keypoints_2d, obs.confidence
    # warm-up: imports, model / basis loading; a failure here shows again in the measured call
    with contextlib.suppress(Exception):
        fn(W[:100], sk, m[:100], **kw)
    exact = _reset_peak()
    rss0 = _status_kib("VmRSS")
    t0 = time.perf_counter()
    r = fn(W, sk, m, **kw)
    dt = time.perf_counter() - t0
    peak = _status_kib("VmHWM") if exact else None
    if peak is None:        # ru_maxrss: KiB on Linux, bytes on macOS
        peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss // (1024 if sys.platform == "darwin" else 1)
    rss0 = rss0 if rss0 is not None else peak
    return {"seconds": dt, "peak_mib": peak / 1024, "delta_mib": max(peak - rss0, 0) / 1024, "exact_peak": exact,
            "pa_mpjpe": float(pa_mpjpe(r.poses_3d, P).mean())}


def measure(method: str, frames: int, *, batch_size: int | None = None, seed: int = 0, threads: int = 1,
            timeout: float | None = None) -> dict:
    """Time ``method`` on ``frames`` frames of :func:`tiled_walk` in a fresh interpreter.

    Returns ``{"seconds", "peak_mib", "delta_mib", "exact_peak", "pa_mpjpe"}`` (module docstring),
    or ``{"error": message}`` when the child fails or runs past ``timeout`` seconds.
    """
    spec = {"method": method, "frames": int(frames), "seed": int(seed), "batch_size": batch_size}
    env = dict(os.environ, **{k: str(threads) for k in _THREAD_VARS})
    cmd = [sys.executable, "-m", "monocap.bench.scaling", "--child", json.dumps(spec)]
    try:
        p = subprocess.run(cmd, check=False, capture_output=True, text=True, env=env, timeout=timeout)
    except subprocess.TimeoutExpired:
        return {"error": f"ran past {timeout:.0f} s"}
    if p.returncode != 0:
        last = (p.stderr.strip().splitlines() or ["no output"])[-1]
        return {"error": f"failed ({last[:120]})"}
    return json.loads(p.stdout.strip().splitlines()[-1])


def _estimate(times: list[tuple[int, float]], frames: int) -> float | None:
    """Runtime (or memory) at ``frames`` extrapolated from the last two sizes, at least linear."""
    if not times:
        return None
    (n1, t1) = times[-1]
    slope = 1.0
    if len(times) >= 2:
        (n0, t0) = times[-2]
        slope = max(1.0, float(np.log(max(t1, 1e-9) / max(t0, 1e-9)) / np.log(n1 / n0)))
    return t1 * (frames / n1) ** slope


def scaling_table(methods, frames=FRAMES, *, seed: int = 0, threads: int = 1, cap_s: float = 240.0,
                  cap_mib: float = 4096.0, progress: bool = True) -> list[dict]:
    """:func:`measure` of each method at each size (ascending), skipping sizes whose extrapolated
    runtime exceeds ``cap_s`` or memory increment ``cap_mib``; one dict per (method, frames), with
    a ``note`` where capped or an ``error`` where the method failed."""
    rows = []
    for name in methods:
        done: list[tuple[int, float]] = []
        mem: list[tuple[int, float]] = []
        for T in sorted(frames):
            est, est_mib = _estimate(done, T), _estimate(mem, T)
            if est is not None and est > cap_s:
                rows.append({"method": name, "frames": T, "note": f"capped: estimated {est:.0f} s > {cap_s:.0f} s"})
                continue
            if est_mib is not None and est_mib > cap_mib:
                rows.append({"method": name, "frames": T,
                             "note": f"capped: estimated {est_mib:.0f} MiB > {cap_mib:.0f} MiB"})
                continue
            if progress:
                print(f"scaling: {name} {T} frames", file=sys.stderr, flush=True)
            r = measure(name, T, seed=seed, threads=threads, timeout=max(4 * cap_s, 60.0) if math.isfinite(cap_s) else None)
            rows.append({"method": name, "frames": T, **r})
            if "error" not in r:
                done.append((T, r["seconds"]))
                mem.append((T, max(r["delta_mib"], 1.0)))
    return rows


def batch_table(batches=BATCHES, *, seed: int = 0, threads: int = 1, progress: bool = True) -> list[dict]:
    """RepNet against its batch size: ``max(batch, 1024)`` frames lifted ``batch`` at a time."""
    rows = []
    for b in batches:
        T = max(int(b), 1024)
        if progress:
            print(f"scaling: repnet batch {b} ({T} frames)", file=sys.stderr, flush=True)
        rows.append({"batch": int(b), "frames": T, **measure("repnet", T, batch_size=int(b), seed=seed,
                                                              threads=threads, timeout=600.0)})
    return rows


def _note(r: dict) -> str:
    if "note" in r or "error" in r:
        return r.get("note") or r["error"]
    return "" if r["exact_peak"] else "peak from ru_maxrss (lower bound)"


def print_scaling(rows: list[dict], batches: list[dict], seed: int, threads: int) -> str:
    """Print the two tables; returns their markdown."""
    ok = lambda r: "seconds" in r
    text = print_table(f"runtime and peak memory against frames (embedded walk 35_01 tiled, camera seed {seed}, "
                       f"{threads} thread)", ["method", "frames", "seconds", "frames per s", "peak RSS increment MiB",
                                               "PA-MPJPE mm", "note"],
                       [[r["method"], r["frames"]] + ([r["seconds"], r["frames"] / r["seconds"], r["delta_mib"],
                                                       r["pa_mpjpe"]] if ok(r) else ["-"] * 4) + [_note(r)]
                        for r in rows])
    if batches:
        text += print_table(f"repnet against batch size (max(batch, 1024) frames, camera seed {seed}, {threads} "
                            f"thread)", ["batch", "frames", "seconds", "frames per s", "ms per batch",
                                         "peak RSS increment MiB", "note"],
                            [[r["batch"], r["frames"]] + ([r["seconds"], r["frames"] / r["seconds"],
                                                           1000 * r["seconds"] * r["batch"] / r["frames"],
                                                           r["delta_mib"]] if ok(r) else ["-"] * 4) + [_note(r)]
                             for r in batches])
    return text


def plot_scaling(path, rows: list[dict], batches: list[dict]) -> Path:
    """Log-log runtime against frames per method (left) and RepNet frames/s against batch (right)."""
    from ..io.atomic import atomic_write
    from ..plots import _pyplot
    plt = _pyplot()
    fig, axes = plt.subplots(1, 2 if batches else 1, figsize=(11 if batches else 6, 4), dpi=120, squeeze=False)
    ax = axes[0, 0]
    for name in dict.fromkeys(r["method"] for r in rows):
        pts = [(r["frames"], r["seconds"]) for r in rows if r["method"] == name and "seconds" in r]
        if pts:
            ax.plot(*zip(*pts), marker="o", label=name)
    ax.set(xscale="log", yscale="log", title="runtime against sequence length", xlabel="frames",
           ylabel="seconds (one thread)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    if batches:
        ax = axes[0, 1]
        pts = [(r["batch"], r["frames"] / r["seconds"]) for r in batches if "seconds" in r]
        if pts:
            ax.plot(*zip(*pts), marker="o", label="repnet")
        ax.set(xscale="log", yscale="log", title="RepNet throughput against batch size", xlabel="batch size",
               ylabel="frames per s")
        ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    out = atomic_write(path, lambda fh: fig.savefig(fh, format="png"))
    plt.close(fig)
    return out


def build_parser() -> OneLineParser:
    """The options of ``monocap bench scaling``."""
    ap = OneLineParser(prog="monocap bench scaling", description=__doc__.splitlines()[0])
    ap.add_argument("--methods", default=None, help="comma list (default: every method of monocap.registry.METHODS)")
    ap.add_argument("--frames", default=",".join(map(str, FRAMES)), help="sequence lengths")
    ap.add_argument("--batches", default=",".join(map(str, BATCHES)), help="repnet batch sizes ('' = none)")
    ap.add_argument("--quick", action="store_true", help=f"frames {QUICK_FRAMES}, repnet batches {QUICK_BATCHES}, "
                    "no caps (so that the rows do not depend on the machine's speed)")
    ap.add_argument("--seed", type=non_negative_count, default=0, help="camera-path seed")
    ap.add_argument("--threads", type=count, default=1, help="BLAS / torch threads of each measurement")
    ap.add_argument("--cap", type=positive, default=240.0, help="skip a size whose extrapolated runtime exceeds this (s)")
    ap.add_argument("--cap-mib", type=positive, default=4096.0, help="skip a size whose extrapolated memory increment "
                    "exceeds this (MiB)")
    ap.add_argument("--plot", type=Path, default=None, help="also write the log-log plot (PNG, needs matplotlib)")
    ap.add_argument("--child", help=argparse.SUPPRESS)
    return ap


def run(argv: list[str] | None = None) -> int:
    from ..registry import METHODS
    ap = build_parser()
    args = ap.parse_args(argv)
    if args.child:
        print(json.dumps(_child(json.loads(args.child))))
        return 0
    methods = [m.strip() for m in args.methods.split(",")] if args.methods else list(METHODS)
    unknown = [m for m in methods if m not in METHODS]
    if unknown:
        ap.error(f"unknown method(s) {', '.join(unknown)}; choose from {', '.join(METHODS)}")
    frames = QUICK_FRAMES if args.quick else tuple(int(x) for x in args.frames.split(",") if x.strip())
    batches = QUICK_BATCHES if args.quick else tuple(int(x) for x in args.batches.split(",") if x.strip())
    if "repnet" not in methods:
        batches = ()
    cmd = command_line("scaling", argv)
    print_preamble("monocap bench scaling", cmd, f"camera path {args.seed}")
    t0 = time.perf_counter()
    caps = {"cap_s": math.inf, "cap_mib": math.inf} if args.quick else {"cap_s": args.cap, "cap_mib": args.cap_mib}
    rows = scaling_table(methods, frames, seed=args.seed, threads=args.threads, **caps)
    brows = batch_table(batches, seed=args.seed, threads=args.threads)
    print_scaling(rows, brows, args.seed, args.threads)
    print(f"bench scaling: {time.perf_counter() - t0:.0f} s wall, one fresh interpreter per measurement\n")
    if args.plot is not None:
        print(f"plot: {plot_scaling(args.plot, rows, brows)}\n")
    return 0


if __name__ == "__main__":
    sys.exit(run())
