"""Inference with a trained RepNet: 2D keypoints -> 3D poses and weak-perspective cameras."""
from __future__ import annotations

from importlib import resources
from pathlib import Path

import numpy as np

from ..errors import InputError
from .data import rotate_2d, upright_rotation
from .lifter import Lifter
from .store import FORMAT, load_model, read_header

__all__ = ["Lifter", "RepNetLifter", "default_model_path", "default_supervised_path", "load_lifter"]

DEFAULT_MODEL = "repnet_h36m_sh.safetensors"
SUPERVISED_MODEL = "supervised_h36m_sh.safetensors"


def default_model_path() -> Path:
    """The shipped model (trained on Human3.6M S1/5/6/7/8 Stacked-Hourglass 2D; see MODEL_CARD.md)."""
    return Path(str(resources.files("monocap") / "models" / DEFAULT_MODEL))


def default_supervised_path() -> Path:
    """The shipped supervised baseline (Martinez et al. 2017 recipe, paired Human3.6M S1/5/6/7/8; MODEL_CARD.md)."""
    return Path(str(resources.files("monocap") / "models" / SUPERVISED_MODEL))


class RepNetLifter(Lifter):
    """A loaded RepNet generator.  :meth:`lift` is batched, float32, gradient-free."""

    def __init__(self, net, header: dict, path: str):
        super().__init__(net, header, path, net.cfg.num_joints)
        #: template-scale output -> metres at the training people's median size
        self.output_scale = float(header.get("output_scale", 1.0))

    def lift(self, keypoints_2d: np.ndarray, visible: np.ndarray | None = None, batch_size: int = 8192):
        """``(T, J, 2)`` pixels (or any unit) -> ``(poses (T, J, 3), K (T, 2, 3), centre (T, 2), scale (T,))``.

        ``poses`` are in the model's canonical frame, in metres at the training people's median
        size (the model's ``output_scale``); the image camera is ``scale * K`` with translation
        ``centre``.
        """
        W = np.asarray(keypoints_2d, dtype=np.float64)
        R = None
        if self.net.cfg.upright:
            # rotate first: the Sec. 5.6 std pools x and y, so it is not rotation invariant itself
            R = upright_rotation(W, self.visibility(W, visible), self.skeleton)
            W = rotate_2d(W, R)
        Wn, centre, scale = self.normalise(W, visible)
        X, K = self.forward(Wn, batch_size)
        if R is not None:                            # the network saw R W = K X + R c, so W = R^T K X + c
            Rt = np.swapaxes(R, -1, -2)
            K, centre = Rt @ K, np.einsum("nab,nb->na", Rt, centre)
        c = self.net.cfg.pose_scale / self.output_scale
        return X / c, K * c, centre, scale


_CACHE: dict[str, Lifter] = {}


def load_lifter(model: str | Path | None = None) -> Lifter:
    """Load (and cache) a lifter model file; ``None`` = the shipped RepNet.

    A RepNet file gives a :class:`RepNetLifter`, a supervised-baseline file
    (:mod:`monocap.supervised`) a ``SupervisedLifter``; both have the same :meth:`~Lifter.lift`.
    The one place that opens either kind: the supervised package (which builds on this one's
    :class:`Lifter`, data and store) is imported only when a file of its format is opened.
    """
    path = Path(model) if model else default_model_path()
    key = str(path.resolve()) if path.exists() else str(path)
    if key not in _CACHE:
        if model is None and not path.is_file():
            raise InputError(f"the shipped RepNet model is missing ({path}); reinstall monocap or pass --model")
        from ..supervised import lift as supervised, store as supervised_store
        fmt = read_header(path, (FORMAT, supervised_store.FORMAT), kind="RepNet")["format"]
        if fmt.startswith(supervised_store.FORMAT):
            _CACHE[key] = supervised.load_supervised_lifter(path)
        else:
            net, header = load_model(path)
            _CACHE[key] = RepNetLifter(net, header, str(path))
    return _CACHE[key]
