"""Inference with a trained supervised baseline, behind RepNet's lifter interface
(:class:`monocap.repnet.lifter.Lifter`).  :data:`FORMATS` registers this package's file format with
its lifter; :func:`monocap.lifters.load_lifter` opens any lifter file by it."""
from __future__ import annotations

import os

import numpy as np

from ..errors import InputError
from ..repnet.data import rotate_2d, upright_rotation
from ..repnet.lifter import BATCH_SIZE, Lifter
from .model import SupervisedNet
from .store import FORMAT, load_supervised

__all__ = ["FORMATS", "SupervisedLifter"]


class SupervisedLifter(Lifter):
    """A loaded supervised baseline with RepNet's lifter interface.

    :meth:`lift` returns poses already in the camera frame, so its cameras ``K`` are
    ``a [I_2 | 0]`` with ``a`` the least-squares scale from the output's x, y to the normalised
    2D input: :meth:`~monocap.repnet.lifter.Lifter.poses_camera_frame` is then the identity.
    """

    net: SupervisedNet

    def __init__(self, net: SupervisedNet, header: dict, path: str):
        super().__init__(net, header, path, net.cfg.num_joints)

    @classmethod
    def load(cls, path: str | os.PathLike) -> SupervisedLifter:
        """The network of a supervised model or checkpoint file (:func:`~monocap.supervised.store.load_supervised`)."""
        net, header = load_supervised(path)
        return cls(net, header, str(path))

    def lift(self, keypoints_2d: np.ndarray, visible: np.ndarray | None = None, batch_size: int = BATCH_SIZE):
        """``(T, J, 2)`` pixels -> ``(poses (T, J, 3) camera frame, metres; K (T, 2, 3); centre (T, 2); scale (T,))``;
        the image camera is ``scale * K`` with translation ``centre``."""
        W = np.asarray(keypoints_2d)
        if W.ndim != 3 or W.shape[1:] != (self.skeleton.num_joints, 2):
            raise InputError(f"keypoints_2d: expected (T, {self.skeleton.num_joints}, 2), got {W.shape}")
        R = None
        if self.net.cfg.upright:
            R = upright_rotation(W, self.visibility(W, visible), self.skeleton)
            W = rotate_2d(W, R)
        Wn, centre, scale = self.normalise(W, visible)
        (X,) = self.forward(Wn, batch_size)
        if R is not None:              # back to the image's own orientation: x, y of the output, 2D, centre
            Rt = np.swapaxes(R, -1, -2)
            X = np.concatenate([rotate_2d(X[..., :2], Rt), X[..., 2:]], -1)
            Wn = rotate_2d(Wn, Rt)
            centre = np.einsum("nab,nb->na", Rt, centre)
        vis = (np.abs(Wn).sum(-1) > 0)[..., None]
        num = (Wn * X[..., :2] * vis).sum((1, 2))
        den = np.maximum((X[..., :2] ** 2 * vis).sum((1, 2)), 1e-12)
        a = num / den
        K = np.zeros((len(X), 2, 3))
        K[:, 0, 0] = K[:, 1, 1] = a
        return X, K, centre, scale

    def poses_camera_frame(self, poses: np.ndarray, K: np.ndarray) -> np.ndarray:
        """The poses are in the camera frame already (a negative fitted scale must not flip them)."""
        return np.asarray(poses, dtype=np.float64)


#: header format -> the lifter that opens it (checkpoints: the same format with ``-checkpoint``)
FORMATS: dict[str, type[Lifter]] = {FORMAT: SupervisedLifter}
