"""The base of every monocap 2D->3D lifter file (RepNet, :mod:`monocap.repnet.lift`; the supervised
baseline, :mod:`monocap.supervised.lift`): one home, so that neither imports the other for it."""
from __future__ import annotations

import os

import numpy as np
import torch

from ..camera import camera_rotation
from ..errors import InputError
from ..skeleton import Skeleton, skeleton_from_json
from .data import normalise_2d

__all__ = ["Lifter"]


class Lifter:
    """What every monocap 2D->3D lifter file shares: the skeleton and ignored joints from the header,
    the Sec. 5.6 input normalisation, batched gradient-free inference.  Subclasses set :meth:`load`
    (their file format) and :meth:`lift`: :class:`monocap.repnet.lift.RepNetLifter`,
    :class:`monocap.supervised.lift.SupervisedLifter`."""

    net: torch.nn.Module

    def __init__(self, net, header: dict, path: str, num_joints: int):
        self.net, self.header, self.path = net, header, path
        try:
            self.skeleton: Skeleton = skeleton_from_json(header["skeleton"], source=f"{path} header")
        except (KeyError, ValueError) as e:
            raise InputError(f"{path}: no valid skeleton in the model header ({e})") from None
        if self.skeleton.num_joints != num_joints:
            raise InputError(f"{path}: skeleton has {self.skeleton.num_joints} joints, the network {num_joints}")
        self.ignored = [self.skeleton.index(n) for n in header.get("ignored_joints", [])]

    @classmethod
    def load(cls, path: str | os.PathLike) -> Lifter:
        """The lifter of a model (or checkpoint) file of this class's format; InputError for another file."""
        raise NotImplementedError

    def normalise(self, keypoints_2d: np.ndarray, visible: np.ndarray | None = None):
        """The network input: ``(normalised (T, J, 2), centre (T, 2), scale (T,))``, the model's
        ignored joints set missing (:func:`monocap.repnet.data.normalise_2d`)."""
        W = np.asarray(keypoints_2d, dtype=np.float64)
        return normalise_2d(W, self.visibility(W, visible), self.skeleton.root)

    def visibility(self, keypoints_2d: np.ndarray, visible: np.ndarray | None = None) -> np.ndarray:
        """``(T, J)`` 1 = the network sees the joint: ``visible > 0`` (all when None) less the ignored joints."""
        vis = np.ones(np.shape(keypoints_2d)[:2]) if visible is None else (np.asarray(visible) > 0).astype(np.float64)
        if self.ignored:
            vis[:, self.ignored] = 0.0
        return vis

    def forward(self, Wn: np.ndarray, batch_size: int = 8192) -> list[np.ndarray]:
        """The network's outputs on normalised input ``(T, J, 2)``, each concatenated over batches."""
        x = torch.from_numpy(np.asarray(Wn, dtype=np.float32))
        outs: list[list[np.ndarray]] = []
        with torch.inference_mode():
            for i in range(0, len(x), batch_size):
                y = self.net(x[i:i + batch_size])
                y = y if isinstance(y, tuple) else (y,)
                if not outs:
                    outs = [[] for _ in y]
                for o, t in zip(outs, y):
                    o.append(t.numpy())
        return [np.concatenate(o).astype(np.float64) for o in outs]

    def lift(self, keypoints_2d: np.ndarray, visible: np.ndarray | None = None, batch_size: int = 8192):
        raise NotImplementedError

    def poses_camera_frame(self, poses: np.ndarray, K: np.ndarray) -> np.ndarray:
        """Rotate canonical poses into each camera's frame with the estimated rotation (Protocol I)."""
        R = camera_rotation(K)
        return poses @ np.swapaxes(R, -1, -2)
