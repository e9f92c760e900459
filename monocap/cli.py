"""``monocap`` command line: the parser assembled from the commands' own (:mod:`monocap.commands`),
dispatch, the one error path and SIGTERM.

    monocap demo
    monocap reconstruct INPUT.npz --method kcs [--skeleton NAME | --skeleton-file F.json] -o OUT.npz
    monocap evaluate PRED.npz GT.npz [--json]
    monocap reconstruct INPUT.npz --method pca|pca-periodic --basis walk|run|jump|BASIS.npz [--beta B] -o OUT.npz
    monocap basis fit FILES... [--skeleton h36m17] [-k 6] -o BASIS.npz
    monocap bench kcs [--paths N] [--quick] [--scaling]
    monocap bench repnet [--model M] [--model-gt M] [--model-nokcs M] [--quick]
    monocap train repnet --h36m DIR [--input-2d sh|gt] [--no-kcs] -o MODEL.safetensors
    monocap classify INPUT.npz --basis walk|run|BASIS.npz [--window W] [--threshold X] [--json]
                     [-o OUT.npz [--nonperiodic-basis jump|BASIS.npz]]
    monocap skeletons
"""
from __future__ import annotations

import argparse
import logging
import sys

import numpy as np

from .bench.registry import NAMES as BENCHMARKS
from .cliargs import OneLineParser
from .commands import basis, demo, lift, plot, reconstruct
from .errors import InputError, Terminated

__all__ = ["main", "build_parser"]


def _fail(msg: str) -> int:
    print(f"monocap: error: {msg}", file=sys.stderr)
    return 2


def _cmd_batch(args) -> int:
    from .batch_cli import cmd_batch
    return cmd_batch(args)


def _cmd_train(args) -> int:
    from .repnet.cli import cmd_train
    return cmd_train(args)


def cmd_bench(args, rest) -> int:
    """``monocap bench NAME ...``: the benchmark's own parser reads everything after NAME."""
    from .bench.registry import get
    return get(args.which).run(rest)


def add_bench_parser(sub) -> None:
    """``monocap bench NAME``, one sub-command per benchmark of :mod:`monocap.bench.registry` (its
    help line says what it reproduces; ``monocap bench NAME -h`` prints the benchmark's options)."""
    from .bench.registry import BENCHMARKS
    p = sub.add_parser("bench", help="reproduce thesis tables (needs ../shared/data); `monocap bench NAME -h` "
                       "lists a benchmark's options")
    names = p.add_subparsers(dest="which", metavar="NAME", required=True)
    for b in BENCHMARKS:
        names.add_parser(b.name, help=b.tables, add_help=False)


def build_parser() -> argparse.ArgumentParser:
    ap = OneLineParser(prog="monocap", description="Markerless 3D human motion capture from one "
                                 "uncalibrated camera (Wandt 2020).")
    sub = ap.add_subparsers(dest="command", required=True)
    reconstruct.add_parser(sub)                 # reconstruct, evaluate
    demo.add_parser(sub)                        # demo, skeletons
    basis.add_parser(sub)                       # basis fit, classify
    plot.add_parser(sub)
    lift.add_parser(sub)
    from .batch_cli import add_batch_parser
    add_batch_parser(sub)

    from .repnet.cli import add_train_parser
    add_train_parser(sub)

    add_bench_parser(sub)
    return ap


#: command -> its function (``bench`` and ``train supervised`` take their own arguments: :func:`_dispatch`)
_HANDLERS = {"reconstruct": reconstruct.run, "evaluate": reconstruct.run_evaluate, "demo": demo.run,
             "skeletons": demo.run_skeletons, "basis": basis.run, "classify": basis.run_classify, "plot": plot.run,
             "train": _cmd_train, "lift": lift.run, "batch": _cmd_batch}


def _os_error_message(command: str, e: OSError) -> str:
    where = " -> ".join(str(f) for f in (e.filename, e.filename2) if f is not None)
    why = e.strerror or str(e) or type(e).__name__
    return f"{command}: {why}" + (f" ({where})" if where else "")


def _on_sigterm(signum, frame):
    raise Terminated()


def main(argv: list[str] | None = None) -> int:
    """Run one ``monocap`` command; returns the exit status.

    Every failure ends in one stderr line ``monocap: error: ...``: bad input and options (exit 2),
    file-system errors (exit 2, with the path and the system's reason), running out of memory
    (exit 2); Ctrl-C prints ``monocap: interrupted`` (exit 130) and SIGTERM ``monocap: terminated``
    (exit 143).  Both unwind the stack first, so the atomic writers remove their temporary files.
    Any other exception is a bug: one line ``monocap: internal error: ...`` (exit 1), the traceback
    with ``MONOCAP_DEBUG=1``.
    """
    import signal
    argv = sys.argv[1:] if argv is None else argv
    try:
        previous = signal.signal(signal.SIGTERM, _on_sigterm)
    except ValueError:                 # not the main thread: leave signals alone
        previous = None
    command = argv[0] if argv else "monocap"
    try:
        # floating-point warnings are not the user's business: results are checked for finiteness
        # before they are written (save_monocap_npz), and a degenerate input is an InputError
        with np.errstate(divide="ignore", invalid="ignore", over="ignore", under="ignore"):
            return _dispatch(argv)
    except BrokenPipeError:            # e.g. `monocap skeletons -v | head`
        try:
            sys.stderr.close()
        except OSError:
            pass
        return 0
    except (InputError, ValueError, KeyError) as e:
        msg = e.args[0] if e.args else str(e)
        return _fail(str(msg).splitlines()[0] if msg else type(e).__name__)
    except OSError as e:
        return _fail(_os_error_message(command, e))
    except MemoryError:
        return _fail(f"{command}: out of memory; use a shorter input or a machine with more memory")
    except KeyboardInterrupt:
        print("monocap: interrupted", file=sys.stderr)
        return 130
    except Terminated:
        print("monocap: terminated", file=sys.stderr)
        return 143
    except Exception as e:          # a bug, not the user's input: one line, the traceback on request
        import os
        if os.environ.get("MONOCAP_DEBUG"):
            raise
        print(f"monocap: internal error: {type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''} "
              f"(a bug: please report it with the command; MONOCAP_DEBUG=1 shows the traceback)", file=sys.stderr)
        return 1
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


def _dispatch(argv: list[str]) -> int:
    ap = build_parser()
    if argv[:1] == ["bench"] and len(argv) >= 2 and argv[1] in BENCHMARKS:
        # everything after `bench NAME` is the benchmark's own (so `monocap bench kcs -h` lists its options)
        return cmd_bench(argparse.Namespace(command="bench", which=argv[1]), argv[2:])
    if argv[:1] == ["bench"]:
        args, rest = ap.parse_known_args(argv)
        return cmd_bench(args, rest)
    if argv[:2] == ["train", "supervised"]:
        from .supervised.cli import main as train_supervised_main
        return train_supervised_main(argv[2:])
    args = ap.parse_args(argv)
    from .console import configure, verbosity_level
    # -q / -v of lift, batch and reconstruct; `skeletons -v` means "list the joints"
    configure(verbosity_level(args.quiet, args.verbose) if args.command in ("lift", "batch", "reconstruct")
              else logging.INFO)
    return _HANDLERS[args.command](args)


if __name__ == "__main__":
    sys.exit(main())
