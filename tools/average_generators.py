"""Average the generator weights of several RepNet files of one training run (weight averaging,
as ``monocap train repnet --ema-half-life`` does during training, for a run that did not).

    python tools/average_generators.py SNAPSHOT... -o averaged.safetensors [--half-life STEPS]

Each SNAPSHOT is a RepNet model or checkpoint file of the same network (for instance the generator
of each checkpoint a run wrote, copied as it was written); checkpoints name their step in the header.
Without ``--half-life`` the average is uniform; with it each file weighs ``0.5 ** (age / STEPS)``,
``age`` = steps before the newest file (an exponential moving average sampled at the files'
steps).  The result is a float32 model file whose header is the newest file's plus ``averaged``
(files, steps, weights); ``tools/ship_repnet.py`` makes the float16 file that ships.  Choose the
files and the half-life on validation data, never on test subjects.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


from monocap.errors import InputError  # noqa: E402
from monocap.repnet.store import load_model, save_model  # noqa: E402
from monocap.skeleton import skeleton_from_json  # noqa: E402


def average_generators(paths: list[str], half_life: float | None = None):
    """``(averaged generator, header of the newest file, {files, steps, weights})``; InputError for
    files of different networks or, with ``half_life``, without a step in their header."""
    if not paths:
        raise InputError("average_generators: no files given")
    nets = [load_model(p) for p in paths]
    cfg = nets[0][1]["config"]
    for p, (_, h) in zip(paths, nets):
        if h["config"] != cfg:
            raise InputError(f"{p}: a different network ({h['config']}) from {paths[0]} ({cfg})")
    steps = [(h.get("position") or {}).get("step") for _, h in nets]
    if half_life is not None:
        if half_life <= 0:
            raise InputError(f"--half-life must be > 0, got {half_life}")
        if any(s is None for s in steps):
            raise InputError(f"{paths[steps.index(None)]}: no training step in the header (a checkpoint has one); "
                             f"--half-life needs the step of every file")
        newest = max(steps)
        w = [0.5 ** ((newest - s) / half_life) for s in steps]
    else:
        w = [1.0] * len(paths)
    w = [x / sum(w) for x in w]
    order = max(range(len(paths)), key=lambda i: -1 if steps[i] is None else steps[i])
    net, header = nets[order]
    sds = [n.state_dict() for n, _ in nets]
    avg = {k: sum(wi * sd[k].double() for wi, sd in zip(w, sds)).float() for k in sds[0]}
    net.load_state_dict(avg)
    return net, header, {"files": [Path(p).name for p in paths], "steps": steps, "weights": [round(x, 6) for x in w],
                         "half_life": half_life}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("files", nargs="+")
    ap.add_argument("-o", "--output", required=True)
    ap.add_argument("--half-life", type=float, help="exponential weights with this half-life in steps (default uniform)")
    args = ap.parse_args()
    if Path(args.output).resolve() in {Path(f).resolve() for f in args.files}:
        raise SystemExit(f"{args.output}: is one of the input files; write the average elsewhere")
    try:
        net, h, facts = average_generators(args.files, args.half_life)
    except InputError as e:
        raise SystemExit(f"average_generators: {e}")
    info = {**h.get("info", {}), "averaged": facts}
    save_model(args.output, net, skeleton=skeleton_from_json(h["skeleton"]), ignored_joints=h["ignored_joints"],
               info=info, output_scale=h.get("output_scale", 1.0))
    print(f"wrote {args.output}: {len(args.files)} generators, steps {facts['steps']}, weights {facts['weights']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
