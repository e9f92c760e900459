"""Supervised-baseline model files: safetensors with the JSON header of every monocap lifter file
(:mod:`monocap.repnet.store`), format ``monocap-supervised``; checkpoints add the Adam state, the
random state and the loop position."""
from __future__ import annotations

from ..errors import InputError
from ..repnet.store import _atomic_save, model_header, model_state, read_header
from ..skeleton import Skeleton
from .model import SupervisedConfig, SupervisedNet

__all__ = ["FORMAT", "VERSION", "KIND", "load_supervised", "save_supervised"]

FORMAT = "monocap-supervised"
VERSION = 1
KIND = "supervised-baseline"


def save_supervised(path, net: SupervisedNet, *, skeleton: Skeleton, ignored_joints=(), info: dict | None = None,
                    half: bool = False) -> None:
    """Write the network to ``path`` atomically; ``half`` stores the weights (not the batch-norm
    statistics and output standardisation, which stay float32) as float16."""
    params = {k for k, _ in net.named_parameters()}
    sd = {k: (v.half() if half and k in params else v.float()) for k, v in net.state_dict().items()
          if not k.endswith("num_batches_tracked")}
    header = model_header(FORMAT, VERSION, net.cfg.to_dict(), skeleton, ignored_joints, "float16" if half else "float32",
                          output="root-relative 3D in the camera frame, metres", info=info or {})
    _atomic_save(sd, header, path)


def load_supervised(path) -> tuple[SupervisedNet, dict]:
    """``(network in eval mode, float32; header)`` from a model or checkpoint file."""
    header = read_header(path, (FORMAT,), kind=KIND, version=VERSION)
    try:
        cfg = SupervisedConfig.from_dict(header["config"])
    except (KeyError, TypeError, ValueError) as e:
        raise InputError(f"{path}: bad supervised-baseline config in the header ({e})") from None
    sd = model_state(path, header, "net.")
    net = SupervisedNet(cfg)
    missing = [k for k in net.state_dict() if k not in sd and not k.endswith("num_batches_tracked")]
    extra = [k for k in sd if k not in net.state_dict()]
    if missing or extra:
        raise InputError(f"{path}: weights do not match the supervised-baseline config "
                         f"(missing {missing[:3]}, unexpected {extra[:3]})")
    try:
        net.load_state_dict(sd, strict=False)
    except RuntimeError as e:
        raise InputError(f"{path}: weights do not match the supervised-baseline config ({str(e).splitlines()[0]})") from None
    net.eval()
    return net, header
