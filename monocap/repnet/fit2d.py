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

Where the detector also gave its own 3D of the person (BlazePose's ``pose_world_landmarks``, from
the same call as its 2D), :func:`blend_detector_3d` first mixes it into the lifter's pose, in each
camera frame (both are camera-aligned; the detector's pose scaled to the lifter's total bone
length), with weight :data:`DETECTOR_3D_WEIGHT`; the fit then starts from and stays near the blend.
The detector's 3D saw the image, the lifter only the 2D, and their errors are partly independent:
on LSP photos (``monocap bench lsp``) the blend's label reprojection is below both.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..camera import camera_scale
from ..errors import InputError
from ..methods.base import Reconstruction
from ..skeleton import Skeleton

__all__ = ["DETECTOR_3D_WEIGHT", "Fit2DConfig", "blend_detector_3d", "fit_reconstruction", "fit_to_2d",
           "symmetric_lengths"]

#: weight of the detector's own 3D in the pose the fit starts from (:func:`blend_detector_3d`; 0 = the
#: lifter's pose alone).  Chosen on the even-numbered half of the 358 LSP photos BlazePose detects
#: (RepNet + mirror average, label reprojection after the fit, torso lengths; weights 0 / 0.25 / 0.5 /
#: 0.6 / 0.75 / 0.9 / 1: 0.1463 / 0.1412 / 0.1385 / 0.1378 / 0.1377 / 0.1386 / 0.1395, BlazePose's own
#: 3D 0.1417); on the odd half 0.1383 -> 0.1337 (BlazePose 0.1389).  LSP has no 3D ground truth: this
#: is the weight at which the 3D agrees best with what people labelled in the photos, not a
#: measured 3D accuracy
DETECTOR_3D_WEIGHT = 0.75


def _check_detector_weight(weight: float) -> None:
    if not 0.0 <= weight <= 1.0:
        raise InputError(f"the detector-3D weight must be in [0, 1] (0 = off), got {weight}")


@dataclass(frozen=True)
class Fit2DConfig:
    """Weights of :func:`fit_to_2d` (module docstring)."""

    w_2d: float = 1.0
    w_bone: float = 10.0
    w_prior: float = 1.0
    w_cam: float = 1.0
    iterations: int = 40
    #: weight of the detector's own 3D where there is one (:func:`blend_detector_3d`), in [0, 1]
    detector_3d: float = DETECTOR_3D_WEIGHT

    def __post_init__(self):
        for k in ("w_2d", "w_bone", "w_prior", "w_cam"):
            v = getattr(self, k)
            if not np.isfinite(v) or v < 0:
                raise InputError(f"Fit2DConfig.{k} must be finite and >= 0, got {v}")
        _check_detector_weight(self.detector_3d)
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


def blend_detector_3d(rec: Reconstruction, detector_poses: np.ndarray, weight: float = DETECTOR_3D_WEIGHT
                      ) -> Reconstruction:
    """``rec``'s poses blended with a detector's own 3D of the same frames, ``detector_poses (T, J, 3)``
    on ``rec``'s skeleton, root-relative, in the camera frame (x right, y down, z away; BlazePose's
    world landmarks through :func:`monocap.detect.blazepose_world_to_h36m17`): per frame
    ``(1 - weight) * rec.poses_camera + weight * k * detector``, ``k`` scaling the detector's pose to
    the lifter's total bone length.  The result is in the camera frame (each camera ``s [I | 0]``
    with the lifter's scale ``s`` and translation); frames where the detector gave no (finite) 3D
    keep the lifter's pose and camera."""
    from ..skeleton import bone_lengths
    D = np.asarray(detector_poses, dtype=np.float64)
    X = rec.poses_camera
    r = rec.skeleton.root
    X = X - X[:, r:r + 1]
    if D.shape != X.shape:
        raise InputError(f"blend_detector_3d: detector poses {D.shape} do not match the lifted poses {X.shape}")
    ok: np.ndarray = np.asarray(np.isfinite(D).all(axis=(1, 2)))
    _check_detector_weight(weight)
    if weight == 0.0 or not ok.any():
        return rec
    D = np.where(ok[:, None, None], D - D[:, r:r + 1], 0.0)
    k = bone_lengths(X, rec.skeleton).sum(-1) / np.maximum(bone_lengths(D, rec.skeleton).sum(-1), 1e-12)
    blend = (1.0 - weight) * X + weight * k[:, None, None] * D
    s = camera_scale(rec.cameras)
    cams = np.zeros_like(rec.cameras)
    cams[:, 0, 0] = cams[:, 1, 1] = s
    poses = np.where(ok[:, None, None], blend, rec.poses_3d - rec.poses_3d[:, r:r + 1])
    cams = np.where(ok[:, None, None], cams, rec.cameras)
    return Reconstruction(poses, cams, rec.translations, rec.skeleton,
                          {**rec.diagnostics, "detector_3d_weight": float(weight), "detector_3d_frames": int(ok.sum())})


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
