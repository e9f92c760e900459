"""Inference with a trained RepNet: 2D keypoints -> 3D poses and weak-perspective cameras.

:data:`FORMATS` registers the file format this package writes with the lifter that opens it;
:func:`monocap.lifters.load_lifter` (above both lifter packages) opens any lifter file by it.
"""
from __future__ import annotations

import os

import numpy as np

from .data import rotate_2d, upright_rotation
from .lifter import BATCH_SIZE, Lifter
from .model import PoseCameraNet
from .store import FORMAT, load_model

__all__ = ["FORMATS", "RepNetLifter"]


class RepNetLifter(Lifter):
    """A loaded RepNet generator.  :meth:`lift` is batched, float32, gradient-free."""

    net: PoseCameraNet

    def __init__(self, net: PoseCameraNet, header: dict, path: str):
        super().__init__(net, header, path, net.cfg.num_joints)
        #: template-scale output -> metres at the training people's median size
        self.output_scale = float(header.get("output_scale", 1.0))

    @classmethod
    def load(cls, path: str | os.PathLike) -> RepNetLifter:
        """The generator of a RepNet model or checkpoint file (:func:`~monocap.repnet.store.load_model`)."""
        net, header = load_model(path)
        return cls(net, header, str(path))

    def lift(self, keypoints_2d: np.ndarray, visible: np.ndarray | None = None, batch_size: int = BATCH_SIZE):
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


#: header format -> the lifter that opens it (checkpoints: the same format with ``-checkpoint``)
FORMATS: dict[str, type[Lifter]] = {FORMAT: RepNetLifter}
