"""RepNet model files and training checkpoints: safetensors, never pickle.

A **model file** holds the generator (pose and camera regressors) and a JSON header
(``__metadata__['monocap']``) with the format tag, the network config, the skeleton's joint names,
the joints the model never saw in training (``ignored_joints``) and free-form training facts.
A **checkpoint** adds the critic, both Adam states, the random-generator state and the loop
position, so ``monocap train repnet --resume`` continues exactly where it stopped.

Loading reads tensors and JSON only (safetensors' format has no code path), so a crafted file
cannot run code; anything that is not a monocap RepNet file is rejected with an
:class:`~monocap.methods.base.InputError`.
"""
from __future__ import annotations

import json
import os
from pathlib import Path

import torch

from ..errors import InputError
from .model import Critic, PoseCameraNet, RepNetConfig

__all__ = ["FORMAT", "save_model", "load_model", "save_checkpoint", "load_checkpoint", "read_header"]

FORMAT = "monocap-repnet"
VERSION = 1


def _atomic_save(tensors: dict, header: dict, path: str | os.PathLike) -> None:
    from safetensors.torch import save_file
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    try:
        save_file({k: v.detach().contiguous().cpu() for k, v in tensors.items()}, str(tmp),
                  metadata={"monocap": json.dumps(header, sort_keys=True)})
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)          # a normal file, not the temporary file's 0600
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def read_header(path: str | os.PathLike, formats: tuple[str, ...] = (FORMAT,), *, kind: str = "RepNet",
                version: int = VERSION) -> dict:
    """The JSON header of a monocap model file whose format is one of ``formats`` (or the same
    with ``-checkpoint``), checked; InputError for anything else.  The defaults read RepNet files;
    :mod:`monocap.repnet.supervised` passes its own format, ``kind`` and ``version``."""
    from safetensors import safe_open
    where = str(path)
    if not Path(path).is_file():
        raise InputError(f"{where}: model file not found")
    try:
        with safe_open(where, framework="pt") as f:
            meta = f.metadata() or {}
    except Exception as e:  # safetensors raises its own error types for a non-safetensors file
        raise InputError(f"{where}: not a monocap {kind} model (not a safetensors file: {e})".splitlines()[0]) from None
    try:
        header = json.loads(meta["monocap"])
    except (KeyError, ValueError):
        raise InputError(f"{where}: a safetensors file, but not a monocap {kind} model (no monocap header)") from None
    if not isinstance(header, dict) or header.get("format") not in formats + tuple(f + "-checkpoint" for f in formats):
        got = header.get("format") if isinstance(header, dict) else None
        raise InputError(f"{where}: format {got!r}, expected {' or '.join(repr(f) for f in formats)}")
    if header.get("version") != version:
        raise InputError(f"{where}: {kind} file version {header.get('version')!r}; this monocap reads version {version}")
    return header


def _load_tensors(path) -> dict[str, torch.Tensor]:
    from safetensors.torch import load_file
    return load_file(str(path))


def save_model(path, generator: PoseCameraNet, *, skeleton, ignored_joints=(), info: dict | None = None,
               half: bool = False, output_scale: float = 1.0) -> None:
    """Write the generator to ``path`` (atomically); ``half`` stores float16 weights."""
    sd = {k: (v.half() if half else v.float()) for k, v in generator.state_dict().items()}
    header = {"format": FORMAT, "version": VERSION, "config": generator.cfg.to_dict(),
              "skeleton": json.loads(skeleton.to_json()), "joints": list(skeleton.joints),
              "ignored_joints": list(ignored_joints), "dtype": "float16" if half else "float32",
              "output_scale": float(output_scale), "info": info or {}}
    _atomic_save(sd, header, path)


def load_model(path) -> tuple[PoseCameraNet, dict]:
    """``(generator in eval mode, float32; header)`` from a model or checkpoint file."""
    header = read_header(path)
    try:
        cfg = RepNetConfig.from_dict(header["config"])
    except (KeyError, TypeError, ValueError) as e:
        raise InputError(f"{path}: bad RepNet config in the header ({e})") from None
    tensors = _load_tensors(path)
    prefix = "gen." if header["format"].endswith("-checkpoint") else ""
    sd = {k[len(prefix):]: v.float() for k, v in tensors.items() if k.startswith(prefix)} if prefix else \
        {k: v.float() for k, v in tensors.items()}
    with torch.device("meta"):            # no random initialisation: the weights come from the file
        net = PoseCameraNet(cfg)
    try:
        net.load_state_dict(sd, strict=True, assign=True)
    except RuntimeError as e:
        raise InputError(f"{path}: weights do not match the RepNet config ({str(e).splitlines()[0]})") from None
    net.eval()
    return net, header


def _opt_tensors(opt: torch.optim.Optimizer, prefix: str) -> tuple[dict, list]:
    sd = opt.state_dict()
    tensors = {}
    for pid, st in sd["state"].items():
        for k, v in st.items():
            tensors[f"{prefix}.{pid}.{k}"] = v if torch.is_tensor(v) else torch.tensor(v)
    return tensors, sd["param_groups"]


def _opt_state(tensors: dict, prefix: str, groups: list) -> dict:
    state: dict = {}
    for name, v in tensors.items():
        if name.startswith(prefix + "."):
            _, pid, k = name.split(".", 2)
            state.setdefault(int(pid), {})[k] = v
    return {"state": state, "param_groups": groups}


def save_checkpoint(path, generator: PoseCameraNet, critic: Critic, opt_g, opt_d, generator_rng: torch.Generator,
                    *, skeleton, ignored_joints, position: dict, info: dict) -> None:
    tensors = {f"gen.{k}": v for k, v in generator.state_dict().items()}
    tensors.update({f"critic.{k}": v for k, v in critic.state_dict().items()})
    tg, groups_g = _opt_tensors(opt_g, "optg")
    td, groups_d = _opt_tensors(opt_d, "optd")
    tensors.update(tg)
    tensors.update(td)
    tensors["rng"] = generator_rng.get_state()
    header = {"format": FORMAT + "-checkpoint", "version": VERSION, "config": generator.cfg.to_dict(),
              "skeleton": json.loads(skeleton.to_json()), "joints": list(skeleton.joints), "ignored_joints": list(ignored_joints), "dtype": "float32",
              "position": position, "groups_g": groups_g, "groups_d": groups_d, "info": info}
    _atomic_save(tensors, header, path)


def load_checkpoint(path, generator: PoseCameraNet, critic: Critic, opt_g, opt_d,
                    generator_rng: torch.Generator) -> dict:
    """Restore everything :func:`save_checkpoint` wrote; returns the header (with ``position``)."""
    header = read_header(path)
    if header["format"] != FORMAT + "-checkpoint":
        raise InputError(f"{path}: a RepNet model, not a training checkpoint; --resume needs a checkpoint")
    if header["config"] != generator.cfg.to_dict():
        raise InputError(f"{path}: checkpoint config {header['config']} differs from this run's {generator.cfg.to_dict()}")
    t = _load_tensors(path)
    generator.load_state_dict({k[4:]: v for k, v in t.items() if k.startswith("gen.")})
    critic.load_state_dict({k[7:]: v for k, v in t.items() if k.startswith("critic.")})
    opt_g.load_state_dict(_opt_state(t, "optg", header["groups_g"]))
    opt_d.load_state_dict(_opt_state(t, "optd", header["groups_d"]))
    generator_rng.set_state(t["rng"])
    return header
