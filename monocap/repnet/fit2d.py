"""Single-image test-time refinement of a lifted pose towards its own 2D keypoints.

A lifter's output reprojects only roughly onto the 2D it was given (on LSP the shipped RepNet is
off by 0.23 torso lengths on average) and its left and right limbs differ in length.  This step
starts from the lifter's pose ``X0`` and camera ``K0`` of each image and minimises, per image and
independently of every other image (no temporal assumption, so it suits photo sets)::

    w_2d    * sum_j v_j |X_j K^T - w_j|^2 / (2 sigma^2 sum_j v_j)  reprojection, relative to the 2D spread
  + w_bone  * sum_b (|X_c(b) - X_p(b)| - L_b)^2 / L^2          bone lengths: the lifter's, left = right
  + w_prior * sum_j |X_j - X0_j|^2 / (J L^2)                    stay near the lifter's pose (its prior)
  + w_cam   * || 2 K K^T / tr(K K^T) - I ||_F^2                 K stays weak perspective (Eq. 5.10)

over ``X`` (root fixed at the origin) and ``K``.  ``sigma^2`` is the variance of the image's
visible 2D coordinates (as in the Sec. 5.6 normalisation), so the terms do not depend on units.  ``L_b`` are the lifter's own bone lengths with
each left/right pair replaced by the pair's mean, and ``L`` their mean: the result keeps the
network's proportions but is symmetric.  The depth the 2D cannot decide stays the network's
(``w_prior``); the 2D term pulls only the image-plane components that the detections support.

Full-batch L-BFGS in torch (the energy is a sum of per-image energies, so one solve refines a whole
batch); gradients by autograd; about 1 ms per image.  The weights were chosen on 3,000 frames of the
held-out sequences of the training subjects (S5 Photo 2, S6 Sitting 1, S8 Eating 1; never S9/S11),
on the shipped supervised baseline's output: PA-MPJPE 57.17 -> 56.72 mm, symmetry 98.0 -> 0.6 mm,
mean reprojection 14.5 -> 9.5 px (``w_2d`` 3 pulls harder to the noisy detections and costs
accuracy: 59.9 mm at ``w_prior`` 0.3).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..camera import camera_scale
from ..errors import InputError
from ..methods.base import Reconstruction
from ..skeleton import Skeleton

__all__ = ["Fit2DConfig", "fit_reconstruction", "fit_to_2d", "symmetric_lengths"]


@dataclass(frozen=True)
class Fit2DConfig:
    """Weights of :func:`fit_to_2d` (module docstring)."""

    w_2d: float = 1.0
    w_bone: float = 10.0
    w_prior: float = 1.0
    w_cam: float = 1.0
    iterations: int = 40

    def __post_init__(self):
        for k in ("w_2d", "w_bone", "w_prior", "w_cam"):
            v = getattr(self, k)
            if not np.isfinite(v) or v < 0:
                raise InputError(f"Fit2DConfig.{k} must be finite and >= 0, got {v}")
        if self.iterations < 1:
            raise InputError(f"Fit2DConfig.iterations must be >= 1, got {self.iterations}")


def symmetric_lengths(poses: np.ndarray, skeleton: Skeleton) -> np.ndarray:
    """Bone lengths ``(N, b)`` of ``poses (N, J, 3)`` with every left/right bone pair set to its mean."""
    P = np.asarray(poses, dtype=np.float64)
    b = np.array(skeleton.bones, dtype=np.int64).reshape(-1, 2)
    L = np.linalg.norm(P[:, b[:, 1]] - P[:, b[:, 0]], axis=-1)
    for i, j in skeleton.bone_pairs:
        L[:, i] = L[:, j] = 0.5 * (L[:, i] + L[:, j])
    return L


def fit_to_2d(poses: np.ndarray, cameras: np.ndarray, keypoints_2d: np.ndarray, visible: np.ndarray,
              skeleton: Skeleton, config: Fit2DConfig | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Refine lifted ``poses (N, J, 3)`` (root-relative) and cameras ``(N, 2, 3)`` towards
    ``keypoints_2d (N, J, 2)`` given in the same units as ``poses @ cameras^T`` (the lifter's
    normalised, root-centred 2D); ``visible (N, J)`` > 0 = observed.  Returns ``(poses, cameras)``."""
    import torch
    cfg = config or Fit2DConfig()
    X0 = np.asarray(poses, dtype=np.float64)
    N, J, _ = X0.shape
    if np.shape(cameras) != (N, 2, 3) or np.shape(keypoints_2d) != (N, J, 2) or np.shape(visible) != (N, J):
        raise InputError(f"fit_to_2d: expected poses (N, J, 3), cameras (N, 2, 3), keypoints (N, J, 2), visible "
                         f"(N, J); got {X0.shape}, {np.shape(cameras)}, {np.shape(keypoints_2d)}, {np.shape(visible)}")
    if N == 0:
        return X0.copy(), np.asarray(cameras, dtype=np.float64).copy()
    r = skeleton.root
    bones = torch.as_tensor(np.array(skeleton.bones, dtype=np.int64).reshape(-1, 2))
    Lsym = symmetric_lengths(X0, skeleton)
    Lmean = np.maximum(Lsym.mean(1, keepdims=True), 1e-9)
    t = {k: torch.as_tensor(v, dtype=torch.float64) for k, v in
         dict(X0=X0 - X0[:, r:r + 1], W=np.nan_to_num(np.asarray(keypoints_2d, dtype=np.float64)),
              v=(np.asarray(visible) > 0).astype(np.float64), L=Lsym, L2=Lmean ** 2).items()}
    nv = t["v"].sum(1).clamp_min(1.0)
    mean2d = (t["W"] * t["v"][..., None]).sum(1) / nv[:, None]
    var2d = (((t["W"] - mean2d[:, None]) ** 2).sum(-1) * t["v"]).sum(1) / (2 * nv)
    norm2d = 2 * nv * var2d.clamp_min(1e-12)
    X = t["X0"].clone().requires_grad_(True)
    K = torch.as_tensor(np.asarray(cameras, dtype=np.float64)).clone().requires_grad_(True)
    eye = torch.eye(2, dtype=torch.float64)

    def energy() -> torch.Tensor:
        Xr = X - X[:, r:r + 1]
        rep = ((Xr @ K.transpose(1, 2) - t["W"]) ** 2).sum(-1)
        e2d = (rep * t["v"]).sum(1) / norm2d
        lb = (Xr[:, bones[:, 1]] - Xr[:, bones[:, 0]]).norm(dim=-1)
        ebone = ((lb - t["L"]) ** 2).sum(1) / t["L2"][:, 0]
        eprior = ((Xr - t["X0"]) ** 2).sum((1, 2)) / (J * t["L2"][:, 0])
        M = K @ K.transpose(1, 2)
        tr = M.diagonal(dim1=1, dim2=2).sum(-1).clamp_min(1e-12)
        ecam = ((2 * M / tr[:, None, None] - eye) ** 2).sum((1, 2))
        return (cfg.w_2d * e2d + cfg.w_bone * ebone + cfg.w_prior * eprior + cfg.w_cam * ecam).sum()

    opt = torch.optim.LBFGS([X, K], lr=1.0, max_iter=cfg.iterations, history_size=20,
                            line_search_fn="strong_wolfe", tolerance_grad=1e-10, tolerance_change=1e-12)

    def closure():
        opt.zero_grad()
        e = energy()
        e.backward()
        return e

    opt.step(closure)
    with torch.no_grad():
        Xr = (X - X[:, r:r + 1]).numpy()
        Kr = K.detach().numpy()
    if not (np.isfinite(Xr).all() and np.isfinite(Kr).all()):      # never worse than the lifter's output
        return X0 - X0[:, r:r + 1], np.asarray(cameras, dtype=np.float64)
    return Xr, Kr


def fit_reconstruction(rec: Reconstruction, keypoints_2d: np.ndarray, visible: np.ndarray,
                       config: Fit2DConfig | None = None) -> Reconstruction:
    """:func:`fit_to_2d` on a lifter's :class:`Reconstruction` of ``keypoints_2d (T, J, 2)`` px with
    ``visible (T, J)``: in its own units (root-centred, divided by each camera's scale), returned in
    pixels again."""
    W, m, sk = keypoints_2d, visible, rec.skeleton
    s = np.maximum(camera_scale(rec.cameras), 1e-12)
    K = rec.cameras / s[:, None, None]
    Wn = (W - rec.translations[:, None]) / s[:, None, None]
    X, K2 = fit_to_2d(rec.poses_3d, K, Wn, m, sk, config)
    cams = K2 * s[:, None, None]
    t = ((W - X @ np.swapaxes(cams, 1, 2)) * (m[..., None] > 0)).sum(1) / np.maximum((m > 0).sum(1), 1)[:, None]
    return Reconstruction(X, cams, t, rec.skeleton, {**rec.diagnostics, "fit_2d": True})
