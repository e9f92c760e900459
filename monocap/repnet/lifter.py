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

__all__ = ["BATCH_SIZE", "Lifter", "MirrorAveraged"]

#: Default inference batch of every lifter: the activations of a 1024-frame batch (4 MB per layer of
#: the 1000-unit networks) stay in the cache, those of 8192 (33 MB) do not.  Measured (2026-12-17,
#: shipped RepNet, 20,000 poses, 2 threads, the machine otherwise idle, 5 alternating runs): median
#: 5281 poses/s at 8192, 6054 at 1024, 6086 at 512, 5926 at 256.
BATCH_SIZE = 1024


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

    def forward(self, Wn: np.ndarray, batch_size: int = BATCH_SIZE) -> list[np.ndarray]:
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

    def lift(self, keypoints_2d: np.ndarray, visible: np.ndarray | None = None, batch_size: int = BATCH_SIZE):
        raise NotImplementedError

    def poses_camera_frame(self, poses: np.ndarray, K: np.ndarray) -> np.ndarray:
        """Rotate canonical poses into each camera's frame with the estimated rotation (Protocol I)."""
        R = camera_rotation(K)
        return poses @ np.swapaxes(R, -1, -2)

    def lift_mirror_averaged(self, keypoints_2d: np.ndarray, visible: np.ndarray | None = None, batch_size: int = BATCH_SIZE):
        """:meth:`lift`, averaged with the lift of the mirror image: the 2D with x negated and left and
        right swapped is lifted too, its camera-frame pose mirrored back, rotated onto the first
        (Procrustes about the root, no scale) and the two averaged bone by bone: the mean of the two
        unit bone directions at the mean of the two lengths (averaging joint positions would shorten
        the bones whose directions disagree).  A person's mirror image is a person, so a lifter
        should be mirror-equivariant; a GAN-trained one is only roughly (the shipped RepNet's two
        lifts differ by 44 mm per joint, median).  Same return as :meth:`lift`, the first lift's
        camera; twice the network time."""
        from ..geometry import procrustes_align
        from ..skeleton import bones_from_poses, poses_from_bones
        W = np.asarray(keypoints_2d, dtype=np.float64)
        vis = None if visible is None else np.asarray(visible)
        X, K, centre, scale = self.lift(W, vis, batch_size)
        f = self.skeleton.flip_indices()
        Wm = W[:, f].copy()
        Wm[..., 0] = -Wm[..., 0]
        Xm, Km, _, _ = self.lift(Wm, None if vis is None else vis[:, f], batch_size)
        r = self.skeleton.root
        R = camera_rotation(K)
        Xc = X @ np.swapaxes(R, -1, -2)                      # poses_camera_frame(X, K)
        Xc = Xc - Xc[:, r:r + 1]
        Xb = self.poses_camera_frame(Xm, Km)[:, f]
        Xb[..., 0] = -Xb[..., 0]
        Xb = np.asarray(procrustes_align(Xb - Xb[:, r:r + 1], Xc, scale=False, translate=False))
        Ba, Bb = bones_from_poses(Xc, self.skeleton), bones_from_poses(Xb, self.skeleton)
        la, lb = np.linalg.norm(Ba, axis=-1, keepdims=True), np.linalg.norm(Bb, axis=-1, keepdims=True)
        d = Ba / np.maximum(la, 1e-12) + Bb / np.maximum(lb, 1e-12)
        d = d / np.maximum(np.linalg.norm(d, axis=-1, keepdims=True), 1e-12)
        Xavg = poses_from_bones(d * (0.5 * (la + lb)), self.skeleton)
        return Xavg @ R, K, centre, scale


class MirrorAveraged:
    """A lifter whose :meth:`lift` is ``lifter``'s :meth:`Lifter.lift_mirror_averaged` (every other
    attribute is ``lifter``'s): what ``reconstruct_repnet`` runs, for code that calls ``lift``."""

    def __init__(self, lifter: Lifter):
        self.inner = lifter

    def __getattr__(self, name: str):
        return getattr(self.inner, name)

    def lift(self, keypoints_2d: np.ndarray, visible: np.ndarray | None = None, batch_size: int = BATCH_SIZE):
        return self.inner.lift_mirror_averaged(keypoints_2d, visible, batch_size)
