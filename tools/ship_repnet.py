"""Copy a trained RepNet model into the package (float16), filling in ``output_scale`` when the
model was trained before monocap stored it.

    python tools/ship_repnet.py RUN.safetensors --h36m ../shared/data/h36m -o monocap/models/repnet_h36m_sh.safetensors

``output_scale`` is recomputed from the model's own training data (the Human3.6M training
subjects named in its header), never from test data.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from monocap.repnet.store import load_model, save_model  # noqa: E402
from monocap.skeleton import skeleton_from_json  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("model")
    ap.add_argument("--h36m", help="Human3.6M folder, to recompute output_scale from the training subjects")
    ap.add_argument("-o", "--output", required=True)
    args = ap.parse_args()
    net, h = load_model(args.model)
    scale = h.get("output_scale")
    if scale is None or scale == 1.0:
        if not args.h36m:
            raise SystemExit("model has no output_scale; pass --h36m to compute it from its training subjects")
        from monocap.repnet.data import h36m_training_set
        d = h["info"]["data"]
        scale = h36m_training_set(args.h36m, tuple(d["subjects"]), d["input_2d"], n_val=0).output_scale
    info = dict(h["info"])
    info["shipped_from"] = Path(args.model).name
    save_model(args.output, net, skeleton=skeleton_from_json(h["skeleton"]), ignored_joints=h["ignored_joints"],
               info=info, half=True, output_scale=scale)
    print(f"wrote {args.output} (output_scale {scale:.4f}, {Path(args.output).stat().st_size / 1e6:.1f} MB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
