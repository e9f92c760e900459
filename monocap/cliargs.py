"""The command line's argument checking, in one place: range-checked number types, a parser
whose errors are one line, output checks before the work and ``monocap lift``'s options.

Every numeric option of every ``monocap`` command takes its type from :func:`number` (defined in
:mod:`monocap.options`, below the methods, whose option dataclasses use it too), so that a
meaningless value (``--lam -1``, ``--gamma inf``, ``--focal -100``) is refused before any work is
done, with a message that names the option, the accepted range and the value given.
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
from pathlib import Path
from typing import NoReturn

from .errors import InputError
from .options import count, fraction, non_negative, non_negative_count, number, positive, unit_interval

__all__ = ["OneLineParser", "add_lift_options", "check_lift_options", "filter_spec", "FILTER_OPTIONS", "check_output",
           "output_problem", "number", "positive", "non_negative", "fraction", "count", "non_negative_count", "formats",
           "lifter_options"]


class OneLineParser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose errors are one stderr line (``monocap <cmd>: error: ...``), exit 2.

    argparse prints the usage block and then the error; a user (and a script reading stderr)
    needs the error, and ``-h`` still prints the usage.
    """

    def error(self, message: str) -> NoReturn:
        msg = " ".join(str(message).split())
        self.exit(2, f"{self.prog}: error: {msg} (see `{self.prog} -h`)\n")

    def exit(self, status: int = 0, message: str | None = None) -> NoReturn:
        if message:
            sys.stderr.write(message)
        raise SystemExit(status)


def output_problem(out: str | os.PathLike, inp=None, *, folder: bool = False) -> str | None:
    """Why ``out`` cannot be written, or None; for checking before any work is done.

    Refused: an empty name, the input itself (inputs are never overwritten), a folder where a file
    is asked for (or a file where a folder is), a missing parent folder, and a folder where no file
    can be created (read-only, no permission, ``/proc``): a probe file is created there and removed.
    ``folder``: ``out`` is an output folder that may not exist yet (its parent must).  ``inp``: one
    input path or several.
    """
    if not str(out).strip():
        return "the output name is empty; give a path with -o"
    out = Path(out)
    inputs = [] if inp is None else ([inp] if isinstance(inp, (str, os.PathLike)) else list(inp))
    if out.exists() and any(out.resolve() == Path(i).resolve() for i in inputs):
        return f"output {str(out)!r} is the input; choose another name (inputs are never overwritten)"
    if folder:
        if out.exists() and not out.is_dir():
            return f"output {str(out)!r} exists and is not a folder; give a folder name"
        parent = out if out.is_dir() else out.parent
    else:
        if out.is_dir():
            return f"output {str(out)!r} is a folder; give a file name (e.g. {str(out / 'result.npz')!r})"
        parent = out.parent
    if not parent.exists():
        return f"output folder {str(parent)!r} does not exist"
    if not parent.is_dir():
        return f"output folder {str(parent)!r} is not a folder"
    try:
        fd, probe = tempfile.mkstemp(prefix=".monocap-probe-", dir=parent)
        os.close(fd)
        os.unlink(probe)
    except OSError as e:
        return f"cannot write in the output folder {str(parent)!r}: {e.strerror or e}"
    return None


def check_output(out: str | os.PathLike, inp=None, *, folder: bool = False) -> None:
    """:func:`output_problem` as an :class:`~monocap.errors.InputError`."""
    problem = output_problem(out, inp, folder=folder)
    if problem:
        raise InputError(problem)


def formats(text: str) -> tuple[str, ...]:
    """An argparse ``type``: ``--formats npz,json,trc`` -> the names (:func:`monocap.export.parse_formats`);
    an unknown name is refused with the list of the valid ones."""
    from .export import parse_formats
    try:
        return parse_formats(text)
    except InputError as e:
        raise argparse.ArgumentTypeError(str(e).removeprefix("--formats: ")) from None


# --------------------------------------------------------------------------- monocap lift's options
#: ``--filter-*`` options: (flag, type, metavar, help); the filters each applies to are in :data:`_FILTER_TAKES`;
#: unset ones take the defaults tuned for the filter's place (monocap.filters.TUNED, README 'Filters')
FILTER_OPTIONS = (
    ("--filter-cutoff", positive, "HZ", "one-euro: the cutoff when still (min_cutoff); butterworth: the cutoff "
     "(below fps / 2)"),
    ("--filter-beta", non_negative, "B", "one-euro: how fast the cutoff rises with speed (per person height/s in 2D, "
     "per m/s in 3D)"),
    ("--filter-d-cutoff", positive, "HZ", "one-euro: cutoff of the speed estimate"),
    ("--filter-window", number(int, lo=3), "FRAMES", "savgol: window (odd)"),
    ("--filter-order", number(int, lo=0, hi=10), "N", "savgol: polynomial degree (< window); butterworth: filter "
     "order (1-10)"),
    ("--filter-sigma", positive, "FRAMES", "gaussian: standard deviation"),
)
#: flag -> (the parameter's name in monocap.filters, the filters that take it)
_FILTER_TAKES = {"--filter-cutoff": ("cutoff", ("one-euro", "butterworth")), "--filter-beta": ("beta", ("one-euro",)),
                 "--filter-d-cutoff": ("d_cutoff", ("one-euro",)), "--filter-window": ("window", ("savgol",)),
                 "--filter-order": ("order", ("savgol", "butterworth")), "--filter-sigma": ("sigma", ("gaussian",))}


def filter_spec(args):
    """The :class:`monocap.filters.FilterSpec` of parsed ``args`` (None for ``--filter none``); an
    :class:`InputError` for a ``--filter-*`` option the chosen filter does not take."""
    from .filters import FilterSpec
    name = getattr(args, "filter", "none") or "none"
    given = {flag: getattr(args, flag[2:].replace("-", "_"), None) for flag in _FILTER_TAKES}
    given = {k: v for k, v in given.items() if v is not None}
    if name == "none":
        extra = [*given, *(["--filter-on"] if getattr(args, "filter_on", None) else [])]
        if extra:
            raise InputError(f"{extra[0]} needs a --filter (one-euro, savgol, butterworth or gaussian)")
        return None
    params = {}
    for flag, v in given.items():
        pname, takes = _FILTER_TAKES[flag]
        if name not in takes:
            raise InputError(f"{flag} applies to --filter {' and '.join(takes)}, not {name}")
        params[pname] = v
    if name == "savgol":
        w = params.get("window")
        if w is not None and w % 2 == 0:
            raise InputError(f"--filter-window must be odd (a centred window), got {w}")
        if w is not None and params.get("order") is not None and params["order"] >= w:
            raise InputError(f"--filter-order {params['order']} must be below --filter-window {w}")
    if name == "butterworth" and params.get("order") == 0:
        raise InputError("--filter-order must be in [1, 10] for butterworth, got 0")
    return FilterSpec(name, getattr(args, "filter_on", None) or "3d", params)


def add_lift_options(p: argparse.ArgumentParser) -> None:
    """The options of ``monocap lift`` after INPUT and -o (shared with ``monocap batch``)."""
    p.add_argument("--method", choices=["auto", "supervised", "repnet", "blazepose", "kcs", "pca", "pca-periodic",
                                        "mean-pose"],
                   default="auto", help="auto = the single-frame lifter the benchmarks show best (today RepNet; "
                   "README 'Which lifter'), refined over the sequence when there are >= 3 frames, fitted to "
                   "its 2D for photos; supervised / repnet = that lifter; blazepose = BlazePose's own 3D (world "
                   "landmarks) from the same detection, a baseline; kcs, pca, ... = a sequence method")
    p.add_argument("--mode", choices=["auto", "sequence", "photos"], default="auto",
                   help="sequence: frames of one video (tracked, refined over time); photos: unrelated images, each "
                        "lifted alone; auto: a video, a keypoint file and a folder of numbered frames of one size "
                        "are sequences, single or several image files and other folders photos")
    p.add_argument("--fit-2d", choices=["auto", "on", "off"], default="auto",
                   help="refine each RepNet pose towards its own 2D keeping symmetric bone lengths "
                        "(monocap.repnet.fit2d); auto = on for photos")
    p.add_argument("--detector-3d", type=unit_interval, metavar="WEIGHT",
                   help="with the fit to the 2D: the weight of the detector's own 3D (BlazePose's world landmarks, "
                        "from the same detection call) in the pose the fit starts from, 0..1; 0 = the lifter's pose "
                        "alone (default 0.75, chosen on LSP photos: monocap.repnet.fit2d)")
    p.add_argument("--mirror-average", choices=["auto", "on", "off"], default="auto",
                   help="auto, repnet, supervised: average each lift with the lift of the mirrored 2D (Lifter."
                        "lift_mirror_averaged); auto = the lifter's default (on for RepNet, off for supervised)")
    p.add_argument("--refine", choices=["auto", "on", "off"], default="auto",
                   help="temporal refinement (monocap.refine): of per-frame RepNet / supervised lifts, and for pca methods "
                        "the person fit (own bone lengths, tie to the 2D); auto = on for sequences")
    p.add_argument("--model", help="auto, repnet, supervised: a lifter model file (RepNet or supervised; default: the "
                   "shipped one of the method)")
    p.add_argument("--basis", help="pca, pca-periodic: pose basis (walk, run, jump or a file from `monocap basis fit`)")
    p.add_argument("--focal", type=positive, help="focal length in px for the root depth (default: the larger image side)")
    p.add_argument("--fps", type=positive, help="frame rate (default: the video's, else 30)")
    p.add_argument("--render", choices=["auto", "mp4", "gif", "none"], default="auto",
                   help="side-by-side render (needs OpenCV): mp4 for sequences, png for one image")
    p.add_argument("--formats", type=formats, metavar="LIST",
                   help="comma list of the outputs to write, from npz,json,csv,bvh,html,video,trc,c3d,angles (or all); "
                        "default npz,json,csv,bvh,html,video (README 'What lift writes'); c3d needs "
                        "pip install 'monocap[biomech]'")
    p.add_argument("--tracking", choices=["auto", "on", "off"], default="auto",
                   help="detector tracking between frames (auto: on for sequences, off for photos)")
    p.add_argument("--people", choices=["auto", "all", "largest"], default="auto",
                   help="several people in a keypoint file (OpenPose, COCO results): all = one result per tracked "
                        "person, <name>_person<N>.* numbered in order of first appearance; largest = the largest "
                        "person of the first frame, followed; auto = all (the detector finds one person anyway)")
    p.add_argument("--track-gap", type=non_negative_count, metavar="FRAMES",
                   help="--people all: frames a person may be unseen and keep their number (default: 1 s at the fps)")
    p.add_argument("--track-min", type=count, metavar="FRAMES",
                   help="--people all: frames a person must be seen in to count, shorter tracks are noise (default 5)")
    p.add_argument("--filter", choices=["none", "one-euro", "savgol", "butterworth", "gaussian"], default="none",
                   help="temporal filter of sequences (monocap.filters; README 'Filters'): one-euro (causal, adaptive), "
                        "savgol, butterworth (zero phase), gaussian; default none")
    p.add_argument("--filter-on", choices=["2d", "3d"], help="with --filter: 3d = the lifted poses, after the "
                   "temporal refinement (default); 2d = the detections before lifting")
    for opt, kind, metavar, what in FILTER_OPTIONS:
        p.add_argument(opt, type=kind, metavar=metavar, help=what + " (default: tuned for the filter and its place, "
                       "README 'Filters')")
    p.add_argument("-q", "--quiet", action="store_true", help="warnings only, no progress bar")
    p.add_argument("-v", "--verbose", action="store_true", help="also debug messages (MediaPipe's own log too)")


def check_lift_options(args) -> None:
    """The option combinations ``monocap lift`` (and ``monocap batch``) refuse before any work."""
    if args.basis and args.method not in ("pca", "pca-periodic"):
        raise InputError(f"--basis applies to --method pca and pca-periodic, not {args.method}")
    if args.model and args.method not in ("auto", "repnet", "supervised"):
        raise InputError(f"--model applies to --method auto, repnet and supervised, not {args.method}")
    if getattr(args, "mirror_average", "auto") != "auto" and args.method not in ("auto", "repnet", "supervised"):
        raise InputError(f"--mirror-average applies to --method auto, repnet and supervised, not {args.method}")
    if getattr(args, "detector_3d", None) is not None:
        if args.method not in ("auto", "repnet", "supervised"):
            raise InputError(f"--detector-3d applies to --method auto, repnet and supervised, not {args.method}")
        if args.fit_2d == "off":
            raise InputError("--detector-3d applies to the fit to the 2D, which --fit-2d off turns off; drop one of them")
    if getattr(args, "formats", None) and "video" in args.formats and args.render == "none":
        raise InputError("--formats has video but --render is none; drop one of them")
    if args.people == "largest" and (args.track_gap is not None or args.track_min is not None):
        raise InputError("--track-gap and --track-min apply to --people all or auto, not largest")
    spec = filter_spec(args)
    if spec is not None and args.fps is not None:
        spec.check(args.fps)


def lifter_options(mirror_average: str | None) -> dict:
    """The lifter keyword arguments of ``--mirror-average`` (none for ``auto``: the lifter's own default)."""
    return {} if mirror_average in (None, "auto") else {"mirror_average": mirror_average == "on"}
