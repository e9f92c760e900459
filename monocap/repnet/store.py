"""RepNet model files and training checkpoints: safetensors, never pickle.

A **model file** holds the generator (pose and camera regressors) and a JSON header
(``__metadata__['monocap']``) with the format tag, the network config, the skeleton's joint names,
the joints the model never saw in training (``ignored_joints``) and free-form training facts.
A **checkpoint** adds the critic, both Adam states, the random-generator state and the loop
position, so ``monocap train repnet --resume`` continues exactly where it stopped.

Loading reads tensors and JSON only (safetensors' format has no code path), so a crafted file
cannot run code; anything that is not a monocap RepNet file is rejected with an
:class:`~monocap.errors.InputError`.

The format-independent half (:func:`model_header`, :func:`read_header`, :func:`model_state`,
:func:`save_state`, :func:`read_checkpoint`, :func:`load_state`) is the one store of every monocap
lifter file: the supervised baseline (:mod:`monocap.supervised.store`) writes its files with it.
"""
from __future__ import annotations

import json
import os
from pathlib import Path

import torch

from ..errors import InputError
from .model import Critic, PoseCameraNet, RepNetConfig

__all__ = ["FORMAT", "save_model", "load_model", "save_checkpoint", "load_checkpoint", "read_header", "model_header",
           "model_state", "save_state", "read_checkpoint", "load_state"]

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
                version: int | None = VERSION) -> dict:
    """The JSON header of a monocap model file whose format is one of ``formats`` (or the same
    with ``-checkpoint``), checked; InputError for anything else.  The defaults read RepNet files;
    :mod:`monocap.supervised.store` passes its own format, ``kind`` and ``version``.  ``version=None``
    leaves the version to the format's own loader (:func:`monocap.lifters.load_lifter` dispatches)."""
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
    if version is not None and header.get("version") != version:
        raise InputError(f"{where}: {kind} file version {header.get('version')!r}; this monocap reads version {version}")
    return header


def _load_tensors(path) -> dict[str, torch.Tensor]:
    from safetensors.torch import load_file
    return load_file(str(path))


def model_header(fmt: str, version: int, config: dict, skeleton, ignored_joints, dtype: str, **extra) -> dict:
    """The header fields every lifter file has (format, version, network config, skeleton, its
    joint names, the joints never seen in training, the stored dtype), plus ``extra``."""
    return {"format": fmt, "version": version, "config": config, "skeleton": json.loads(skeleton.to_json()),
            "joints": list(skeleton.joints), "ignored_joints": list(ignored_joints), "dtype": dtype, **extra}


def model_state(path, header: dict, prefix: str) -> dict[str, torch.Tensor]:
    """The network's float32 state dict from a model file, or from a checkpoint (whose network
    tensors are stored under ``prefix``)."""
    tensors = _load_tensors(path)
    if not header["format"].endswith("-checkpoint"):
        return {k: v.float() for k, v in tensors.items()}
    return {k[len(prefix):]: v.float() for k, v in tensors.items() if k.startswith(prefix)}


def save_state(path, header: dict, modules: dict, optimizers: dict, rng: torch.Tensor) -> None:
    """Write a training checkpoint atomically: each of ``modules`` (``{prefix: nn.Module}``) under
    its prefix, each optimizer of ``optimizers`` (``{prefix: (header key, optimizer)}``) as its
    tensors under the prefix and its param groups under the header key, and the random state."""
    tensors = {f"{p}.{k}": v for p, m in modules.items() for k, v in m.state_dict().items()}
    header = dict(header)
    for prefix, (key, opt) in optimizers.items():
        t, header[key] = _opt_tensors(opt, prefix)
        tensors.update(t)
    tensors["rng"] = rng
    _atomic_save(tensors, header, path)


def read_checkpoint(path, config: dict, formats: tuple[str, ...] = (FORMAT,), *, kind: str = "RepNet",
                    version: int = VERSION) -> dict:
    """The header of a training checkpoint of this run's network ``config``; InputError for a
    model file or a checkpoint of another config."""
    header = read_header(path, formats, kind=kind, version=version)
    if header["format"] != formats[0] + "-checkpoint":
        raise InputError(f"{path}: a {kind} model, not a training checkpoint; --resume needs a checkpoint")
    if header["config"] != config:
        raise InputError(f"{path}: checkpoint config {header['config']} differs from this run's {config}")
    return header


def load_state(path, header: dict, modules: dict, optimizers: dict) -> torch.Tensor:
    """Restore what :func:`save_state` wrote into ``modules`` and ``optimizers`` (the same dicts);
    returns the stored random state."""
    t = _load_tensors(path)
    for p, m in modules.items():
        m.load_state_dict({k[len(p) + 1:]: v for k, v in t.items() if k.startswith(p + ".")})
    for prefix, (key, opt) in optimizers.items():
        opt.load_state_dict(_opt_state(t, prefix, header[key]))
    return t["rng"]


def save_model(path, generator: PoseCameraNet, *, skeleton, ignored_joints=(), info: dict | None = None,
               half: bool = False, output_scale: float = 1.0) -> None:
    """Write the generator to ``path`` (atomically); ``half`` stores float16 weights."""
    sd = {k: (v.half() if half else v.float()) for k, v in generator.state_dict().items()}
    header = model_header(FORMAT, VERSION, generator.cfg.to_dict(), skeleton, ignored_joints,
                          "float16" if half else "float32", output_scale=float(output_scale), info=info or {})
    _atomic_save(sd, header, path)


def load_model(path) -> tuple[PoseCameraNet, dict]:
    """``(generator in eval mode, float32; header)`` from a model or checkpoint file."""
    header = read_header(path)
    try:
        cfg = RepNetConfig.from_dict(header["config"])
    except (KeyError, TypeError, ValueError) as e:
        raise InputError(f"{path}: bad RepNet config in the header ({e})") from None
    sd = model_state(path, header, "gen.")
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
                    *, skeleton, ignored_joints, position: dict, info: dict, ema: torch.nn.Module | None = None) -> None:
    """The training state; ``ema``, the generator's weight average
    (``torch.optim.swa_utils.AveragedModel``), under the prefix ``ema`` when given."""
    header = model_header(FORMAT + "-checkpoint", VERSION, generator.cfg.to_dict(), skeleton, ignored_joints,
                          "float32", position=position, info=info, ema=ema is not None)
    modules = {"gen": generator, "critic": critic, **({"ema": ema} if ema is not None else {})}
    save_state(path, header, modules, {"optg": ("groups_g", opt_g), "optd": ("groups_d", opt_d)},
               generator_rng.get_state())


def load_checkpoint(path, generator: PoseCameraNet, critic: Critic, opt_g, opt_d,
                    generator_rng: torch.Generator, *, ema: torch.nn.Module | None = None) -> dict:
    """Restore everything :func:`save_checkpoint` wrote; returns the header (with ``position``;
    ``header["ema"]`` says whether the file held a weight average, restored into ``ema`` if given)."""
    header = read_checkpoint(path, generator.cfg.to_dict())
    modules = {"gen": generator, "critic": critic, **({"ema": ema} if ema is not None and header.get("ema") else {})}
    generator_rng.set_state(load_state(path, header, modules,
                                       {"optg": ("groups_g", opt_g), "optd": ("groups_d", opt_d)}))
    return header
