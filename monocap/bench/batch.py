"""Throughput and memory of ``monocap batch``: the local pool and Ray, with 1 and 2 workers.

Inputs are written to a temporary folder (no shared data needed):

* ``keypoints``: ``--items`` monocap npz files of ``--frames`` frames each: the embedded CMU walk
  35_01 (:func:`monocap.data.demo_walk`) played forwards and backwards to the length, item ``k``
  through its own simulated camera path (:func:`monocap.simulate.simulate_observations`, seed
  ``--seed + k``), lifted with KCS and with RepNet (``--method repnet``: RepNet + refinement);
  ``--render none``, as for a keypoint archive with no images to draw on;
* ``videos``: ``--videos`` clips of ``--video-frames`` frames at 320x256 made from the embedded test
  photo (``--photo``, default tests/data/astronaut_256.jpg, the person sliding across the frame, each clip its own
  start), with every default of ``monocap lift`` (BlazePose, ``--method auto``, refinement, all
  exports, the MP4).

Each (workload, engine, workers) is one ``run_batch`` into a fresh OUTDIR.  ``start-up`` is the time
until every worker has loaded its models (process spawn, Ray start, imports, RepNet, MediaPipe);
``items/s`` counts the rest, the time the items take once the workers are up, which is what a long
batch sees; ``wall`` is everything.  ``worker CPU %`` (CPU time / wall time of the items in the
workers) and ``other busy cores`` (the machine's busy cores from /proc/stat minus the items' CPU:
the driver, Ray's daemons and anything else running) say whether each worker had a core to itself;
``--repeat N`` keeps the fastest of N runs of each configuration.  Memory: ``--memory-items`` keypoint items with RepNet on each
engine with 2 workers, each worker's VmRSS after every item (``rss_mb`` in batch.jsonl, read from
/proc/self/status by the worker).

    monocap bench batch [--items 50] [--frames 300] [--videos 10] [--memory-items 200] [--quick]
"""
from __future__ import annotations

import json
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from ..cliargs import OneLineParser, count, non_negative_count
from .common import DEFAULT_PHOTO, add_photo_option, command_line, print_preamble, print_table, read_photo

def _options(method: str, render: str) -> dict:
    return {"method": method, "model": None, "basis": None, "mode": "auto", "refine": "auto", "fit_2d": "auto",
            "focal": None, "fps": None, "render": render, "tracking": "auto"}


def make_keypoint_files(folder: Path, n: int, frames: int, seed: int = 0) -> list[Path]:
    """``n`` monocap npz files of ``frames`` frames of the CMU walk, each through its own camera."""
    from ..data import demo_walk
    from ..io.npz import save_monocap_npz
    from ..simulate import simulate_observations
    P, sk = demo_walk()
    period = 2 * len(P) - 2
    t = np.arange(frames) % period
    P = P[np.where(t < len(P), t, period - t)]              # forwards, backwards, ...: no jump at the seams
    folder.mkdir(parents=True, exist_ok=True)
    out = []
    for k in range(n):
        obs = simulate_observations(P, sk, seed=seed + k)
        out.append(save_monocap_npz(folder / f"walk_{k:03d}.npz", keypoints_2d=obs.keypoints_2d,
                                    confidence=obs.confidence, skeleton=sk, fps=30.0))
    return out


def make_videos(folder: Path, n: int, frames: int, photo: Path = DEFAULT_PHOTO) -> list[Path]:
    """``n`` 320x256 mp4 clips of the 256x256 ``photo`` sliding across the frame (clip ``k`` starts at ``k``)."""
    import cv2
    src = cv2.resize(read_photo(photo), (256, 256))
    folder.mkdir(parents=True, exist_ok=True)
    out = []
    for k in range(n):
        path = folder / f"clip_{k:02d}.mp4"
        w = cv2.VideoWriter(str(path), cv2.VideoWriter.fourcc(*"mp4v"), 10.0, (320, 256))
        for t in range(frames):
            x = (2 * k + t) % 129                # 0..64 px right, then back
            x = x if x <= 64 else 128 - x
            canvas = np.full((256, 320, 3), 200, np.uint8)
            canvas[:, x:x + 256] = src
            w.write(canvas)
        w.release()
        out.append(path)
    return out


def _busy_jiffies() -> int | None:
    """CPU time of the whole machine so far (all cores, clock ticks, /proc/stat), or None."""
    try:
        with open("/proc/stat") as fh:
            v = [int(x) for x in fh.readline().split()[1:]]
        return sum(v) - v[3] - v[4]           # all but idle and iowait
    except (OSError, ValueError, IndexError):
        return None


class _Timed:
    """An engine that notes when its workers are up (the end of start-up) and when the items are done."""

    def __init__(self, engine):
        self.engine, self.t_up, self.t_done, self.busy = engine, None, None, [None, None]

    def start(self, *a, **kw):
        self.engine.start(*a, **kw)
        self.t_up, self.busy[0] = time.perf_counter(), _busy_jiffies()

    def run(self, *a, **kw):
        self.engine.run(*a, **kw)
        self.t_done, self.busy[1] = time.perf_counter(), _busy_jiffies()

    def close(self, *a, **kw):
        self.engine.close(*a, **kw)

    def describe(self):
        return self.engine.describe()


def _engine(name: str, workers: int):
    from ..batch_cli import make_engine
    return make_engine(name, workers=workers)


def run_one(inputs, outdir: Path, options: dict, engine: str, workers: int) -> dict:
    """One ``run_batch``: items/s once the workers are up, start-up, wall, and how busy the machine was."""
    from ..batch import run_batch
    eng = _Timed(_engine(engine, workers))
    t0 = time.perf_counter()
    s = run_batch([str(p) for p in inputs], outdir, options, engine=eng, progress=False)
    wall = time.perf_counter() - t0
    bad = [r for r in s.records if r["status"] != "ok"]
    if bad:
        raise SystemExit(f"monocap bench batch: {len(bad)} item(s) failed, e.g. {bad[0]['input']}: {bad[0]['error']}")
    run_s = eng.t_done - eng.t_up
    cpu = sum(r["cpu_s"] for r in s.records)
    other = float("nan")
    if None not in eng.busy:
        # cores busy with anything but the items: the driver, Ray's daemons, other jobs on the machine
        other = ((eng.busy[1] - eng.busy[0]) / os.sysconf("SC_CLK_TCK") - cpu) / run_s
    return {"items": len(s.records), "startup_s": eng.t_up - t0, "run_s": run_s, "wall_s": wall,
            "items_per_s": len(s.records) / run_s, "item_s": float(np.mean([r["seconds"] for r in s.records])),
            "cpu_pct": 100 * cpu / sum(r["seconds"] for r in s.records), "other_cores": other,
            "records": s.records}


def _rss_rows(label: str, records: list[dict]) -> list[list]:
    rows = []
    by_worker: dict[str, list] = {}
    for r in records:
        by_worker.setdefault(r["worker"], []).append(r["rss_mb"])
    for w, rss in sorted(by_worker.items()):
        rss = [x for x in rss if x is not None]
        if not rss:
            continue
        ref = rss[min(9, len(rss) - 1)]
        rows.append([label, w.split(":")[-1], len(rss), rss[0], ref, rss[-1], max(rss), rss[-1] - ref])
    return rows


def _loadavg() -> str:
    try:
        return "%.2f" % os.getloadavg()[0]
    except OSError:
        return "?"


def build_parser() -> OneLineParser:
    """The options of ``monocap bench batch``."""
    ap = OneLineParser(prog="monocap bench batch", description=__doc__.splitlines()[0])
    ap.add_argument("--items", type=count, default=50, help="keypoint files (default 50)")
    ap.add_argument("--frames", type=count, default=300, help="frames per keypoint file (default 300)")
    ap.add_argument("--videos", type=non_negative_count, default=10, help="video clips (default 10; 0 = none)")
    ap.add_argument("--video-frames", type=count, default=30, help="frames per clip (default 30)")
    ap.add_argument("--memory-items", type=non_negative_count, default=200,
                    help="items of the memory run (default 200; 0 = none)")
    ap.add_argument("--memory-frames", type=count, default=100, help="frames per item of the memory run (default 100)")
    ap.add_argument("--engines", default="local,ray", help="comma list of local, ray (default both)")
    ap.add_argument("--workers", default="1,2", help="comma list of worker counts (default 1,2)")
    ap.add_argument("--seed", type=non_negative_count, default=0, help="first camera-path seed (default 0)")
    ap.add_argument("--workloads", default="kcs,repnet,videos", help="comma list of kcs, repnet, videos (default all)")
    ap.add_argument("--repeat", type=count, default=1, help="runs of each configuration, the fastest kept (default 1)")
    ap.add_argument("--quick", action="store_true", help="10 files of 100 frames, 4 clips of 10 frames, 20 memory items")
    add_photo_option(ap)
    return ap


def run(argv: list[str] | None = None) -> int:
    ap = build_parser()
    args = ap.parse_args(argv)
    if args.quick:
        args.items, args.frames, args.videos, args.video_frames, args.memory_items = 10, 100, min(args.videos, 4), 10, 20
    loads = [x.strip() for x in args.workloads.split(",") if x.strip()]
    if not loads or set(loads) - {"kcs", "repnet", "videos"}:
        ap.error(f"--workloads: give a comma list of kcs, repnet, videos, got {args.workloads!r}")
    engines = [e.strip() for e in args.engines.split(",") if e.strip()]
    for e in engines:
        if e not in ("local", "ray"):
            ap.error(f"--engines: unknown engine {e!r} (local, ray)")
    try:
        workers = [int(count(w)) for w in args.workers.split(",") if w.strip()]     # count() is typed float
    except Exception as e:
        ap.error(f"--workers: {e}")
    if "ray" in engines:
        from ..batch_ray import require_ray
        try:
            require_ray()
        except Exception as e:
            print(f"monocap bench batch: error: {e}", file=sys.stderr)
            return 2
    from ..detect import detector_available
    videos = args.videos if detector_available() else 0
    cmd = command_line("batch", argv)
    print_preamble("monocap bench batch", cmd, f"camera paths {args.seed}..{args.seed + args.items - 1}",
                   [f"started {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, load average {_loadavg()}"])
    if not videos and args.videos:
        print("videos: skipped (no mediapipe: pip install 'monocap[detect]')\n")
    rows: list[list] = []
    results: dict[tuple[str, str, int], dict] = {}
    with tempfile.TemporaryDirectory(prefix="monocap-bench-batch-") as tmp_name:
        tmp = Path(tmp_name)
        kp = make_keypoint_files(tmp / "keypoints", args.items, args.frames, args.seed)
        work = []
        for method, name in (("kcs", "KCS"), ("repnet", "RepNet")):
            if method in loads:
                work.append((f"{args.items} keypoint files x {args.frames} frames, {name}", kp, _options(method, "none")))
        if videos and "videos" in loads:
            work.append((f"{videos} videos x {args.video_frames} frames, all outputs",
                         make_videos(tmp / "videos", videos, args.video_frames, args.photo), _options("auto", "auto")))
        k = 0
        for label, inputs, opts in work:
            for w in workers:
                for eng in engines:          # local and Ray side by side, so that both see the same machine
                    best: dict | None = None
                    for _ in range(args.repeat):
                        k += 1
                        r = run_one(inputs, tmp / f"out{k}", opts, eng, w)
                        print(f"  {label}, {eng}, {w} worker(s): {r['items_per_s']:.3f} items/s (start-up "
                              f"{r['startup_s']:.1f} s, wall {r['wall_s']:.1f} s, worker CPU {r['cpu_pct']:.0f} %, "
                              f"other busy cores {r['other_cores']:.2f})", file=sys.stderr, flush=True)
                        if best is None or r["items_per_s"] > best["items_per_s"]:
                            best = r
                    assert best is not None         # --repeat is at least 1
                    results[(label, eng, w)] = best
        for label, _, _ in work:
            for eng in engines:
                for w in workers:
                    r = results[(label, eng, w)]
                    base, local = results.get((label, eng, workers[0])), results.get((label, "local", w))
                    rows.append([label, eng, w, r["startup_s"], r["item_s"], r["cpu_pct"], r["other_cores"],
                                 r["items_per_s"], r["items_per_s"] / base["items_per_s"] if base else float("nan"),
                                 (local["items_per_s"] / r["items_per_s"] - 1) * 100 if eng != "local" and local
                                 else float("nan"), r["wall_s"]])
        print_table("throughput (items/s once the workers are up; speed-up over the first worker count; Ray's "
                    "overhead over the local pool at the same worker count)",
                    ["workload", "engine", "workers", "start-up s", "s per item (in worker)", "worker CPU %",
                     "other busy cores", "items/s", "speed-up", "ray overhead %", "wall s"], rows)
        mem_rows = []
        if args.memory_items:
            mk = make_keypoint_files(tmp / "memory", args.memory_items, args.memory_frames, args.seed)
            for eng in engines:
                r = run_one(mk, tmp / f"mem_{eng}", _options("repnet", "none"), eng, 2)
                mem_rows += _rss_rows(eng, r["records"])
                with open(tmp / f"mem_{eng}.json", "w") as fh:
                    json.dump([[x["worker"], x["rss_mb"]] for x in r["records"]], fh)
            print_table(f"memory per worker over {args.memory_items} RepNet items of {args.memory_frames} frames "
                        f"(VmRSS MB after the item; growth = last - after the 10th)",
                        ["engine", "worker pid", "items", "after 1st", "after 10th", "last", "max", "growth MB"],
                        mem_rows)
    print(f"finished {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, load average {_loadavg()}")
    return 0
