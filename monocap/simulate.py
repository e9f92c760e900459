"""Simulated 2D observations of a 3D sequence: camera paths, projection, noise, occlusion.

Implements the CMU protocol of ../shared/PROTOCOLS.md (thesis Sec. 4.1.6, 4.2.6): a camera with
random azimuth U(0°, 360°) and elevation U(-10°, 30°) and "little or no camera motion" (azimuth
drift U(-0.2°, +0.2°) per frame), the person about 200 px tall, Gaussian noise with
σ = k % of the largest 2D range of motion of any joint (Sec. 4.1.6.8), and random or structured
occlusion (Sec. 4.1.6.7, Figs. 4.15/4.16).

Conventions:

* World: **Y up** (``up_axis='z'`` converts a Z-up sequence such as Human3.6M first).  Azimuth 0
  puts the camera on the +Z side looking towards -Z (frontal view of a person facing +Z, the rest
  frame of :mod:`monocap.skeleton`); positive elevation puts it above, looking down.
* Camera rotation ``R`` (world -> camera): rows ``r1`` = image x (right), ``r2`` = image y
  (**down**), ``r3 = r1 x r2`` = viewing direction.  A Y-up person appears upright, head at
  smaller image y.  The weak-perspective camera is ``K = s [r1; r2]`` (``(2, 3)``, STYLE.md), so
  ``K K^T = s^2 I`` (Eq. 4.16-4.17) and ``x_2d = X K^T + t``.
* Units: 3D in metres, 2D in pixels, angles in degrees.

Randomness: one integer ``seed`` is split (``np.random.SeedSequence(seed).spawn(3)``) into
independent streams for the camera path, the noise and the occlusion, so changing the noise
level does not change the camera path or which entries are occluded, and occlusion sets are
nested (the 5 % set is inside the 10 % set for the same seed).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from .camera import perspective_project, weak_perspective_project
from .observations import Observations
from .skeleton import Skeleton, builtin_defs

__all__ = ["Observation", "camera_path", "corrupt_keypoints", "camera_rotations", "simulate_observations", "arm_joint_names",
           "AZIMUTH_RANGE_DEG", "ELEVATION_RANGE_DEG", "DRIFT_RANGE_DEG"]

AZIMUTH_RANGE_DEG = (0.0, 360.0)
ELEVATION_RANGE_DEG = (-10.0, 30.0)
DRIFT_RANGE_DEG = (-0.2, 0.2)
#: Image position (px) of the sequence's mean root position.
IMAGE_CENTRE = (500.0, 500.0)

# Z-up world -> Y-up world: (x, y, z) -> (x, z, -y), a rotation by -90° about X.
_Z_TO_Y_UP = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])


# ====================================================================== camera paths
def camera_rotations(azimuth_deg: np.ndarray, elevation_deg: np.ndarray) -> np.ndarray:
    """World -> camera rotations ``(..., 3, 3)`` for a Y-up world (rows: image x, image y down, view).

    The camera sits at azimuth ``a`` around the vertical axis (0° = on +Z) and elevation ``e``
    (positive = above) and looks at the origin: its viewing direction is
    ``-(cos e sin a, sin e, cos e cos a)``.
    """
    a = np.deg2rad(np.asarray(azimuth_deg, dtype=np.float64))
    e = np.deg2rad(np.asarray(elevation_deg, dtype=np.float64))
    a, e = np.broadcast_arrays(a, e)
    forward = -np.stack([np.cos(e) * np.sin(a), np.sin(e), np.cos(e) * np.cos(a)], -1)
    right = np.stack([np.cos(a), np.zeros_like(a), -np.sin(a)], -1)       # forward x world-up, normalised
    down = np.cross(forward, right)                                        # so that right x down = forward
    return np.stack([right, down, forward], -2)


def _draw_angles(T: int, rng: np.random.Generator, azimuth, elevation, drift, static) -> tuple[float, float, float]:
    # Always draw all three, in a fixed order, so fixing one angle leaves the others' draws unchanged.
    az = rng.uniform(*AZIMUTH_RANGE_DEG)
    el = rng.uniform(*ELEVATION_RANGE_DEG)
    dr = rng.uniform(*DRIFT_RANGE_DEG)
    if static and drift not in (None, 0, 0.0):
        raise ValueError(f"camera_path: static=True contradicts drift_deg_per_frame={drift}")
    az = az if azimuth is None else float(azimuth)
    el = el if elevation is None else float(elevation)
    dr = 0.0 if static else (dr if drift is None else float(drift))
    if not -90.0 < el < 90.0:
        raise ValueError(f"camera_path: elevation must be within (-90, 90) degrees, got {el}")
    return az, el, dr


def camera_path(T: int, rng: np.random.Generator, *, azimuth: float | None = None,
                elevation: float | None = None, drift_deg_per_frame: float | None = None,
                static: bool = False) -> np.ndarray:
    """A random camera path of ``T`` world -> camera rotations ``(T, 3, 3)``, Y-up world.

    PROTOCOLS.md (CMU): azimuth U(0°, 360°), elevation U(-10°, 30°), azimuth drift U(-0.2°, 0.2°)
    per frame ("little or no camera motion", Sec. 4.2.6), none if ``static``.  Given values
    replace the random ones (degrees); frame t has azimuth ``azimuth + t * drift``.

    Example:
        >>> R = camera_path(5, np.random.default_rng(0))
        >>> R.shape, bool(np.allclose(R @ R.transpose(0, 2, 1), np.eye(3)))
        ((5, 3, 3), True)
    """
    if int(T) != T or T < 1:
        raise ValueError(f"camera_path: T must be a positive integer, got {T}")
    az, el, dr = _draw_angles(int(T), rng, azimuth, elevation, drift_deg_per_frame, static)
    t = np.arange(int(T), dtype=np.float64)
    return camera_rotations(az + dr * t, np.full(int(T), el))


# ====================================================================== observations
@dataclass
class Observation:
    """Simulated 2D observations of a 3D sequence plus the ground truth that produced them.

    Attributes:
        keypoints_2d: ``(T, J, 2)`` pixels, x right, y down; NaN where occluded.
        confidence: ``(T, J)`` 1 = observed, 0 = occluded.
        cameras: ``(T, 2, 3)`` true weak-perspective cameras ``s [r1; r2]`` (for ``projection=
            'perspective'`` the rotation rows scaled by ``f / distance``).
        translations: ``(T, 2)`` pixels; weak perspective: ``keypoints_2d = poses @ K^T + t``
            exactly (before noise) for the input poses in the (Y-up) world frame.
        rotations: ``(T, 3, 3)`` world -> camera rotations for the *input* world frame (Z-up input
            included), rows image x, image y (down), viewing direction.
        poses_cam: ``(T, J, 3)`` ground-truth poses in camera coordinates, root-relative, metres
            (``(X - X_root) @ R^T``; what Protocol-I MPJPE compares against).
        keypoints_2d_clean: ``(T, J, 2)`` the projection before noise and occlusion.
        skeleton: the poses' skeleton.
        seed: the seed that reproduces this observation.
        params: every setting and drawn value (angles, scale, σ in px, ...).
    """

    keypoints_2d: np.ndarray
    confidence: np.ndarray
    cameras: np.ndarray
    translations: np.ndarray
    rotations: np.ndarray
    poses_cam: np.ndarray
    keypoints_2d_clean: np.ndarray
    skeleton: Skeleton
    seed: int
    params: dict = field(default_factory=dict)

    @property
    def observations(self) -> Observations:
        """The 2D as :class:`~monocap.observations.Observations` (what a method takes; no ground truth)."""
        return Observations(self.keypoints_2d, self.confidence, self.skeleton)


def arm_joint_names(skeleton: Skeleton | str, side: str = "left") -> tuple[str, str, str]:
    """Shoulder, elbow and wrist names of one arm of a built-in skeleton (Fig. 4.15 occlusion), from
    its definition (:attr:`monocap.skeleton.BuiltinDef.arms`).

    Example:
        >>> arm_joint_names("h36m17", "right")
        ('RShoulder', 'RElbow', 'RWrist')
    """
    name = skeleton if isinstance(skeleton, str) else skeleton.name
    defs = builtin_defs()
    if name not in defs:
        raise KeyError(f"arm_joint_names: no arm definition for skeleton {name!r}; "
                       f"pass occlude_joints names explicitly (known: {', '.join(defs)})")
    if side not in ("left", "right"):
        raise ValueError(f"arm_joint_names: side must be 'left' or 'right', got {side!r}")
    return defs[name].arms[0 if side == "left" else 1]


def _max_range_of_motion(points_2d: np.ndarray) -> float:
    """Largest per-axis range (px) over frames of any joint of per-frame centred 2D points.

    Sec. 4.1.6.8: "the maximal range of motion of the most moving 2D point".  The methods centre
    W per frame (Eq. 3.20), so global image translation is removed first; otherwise a walk
    across the image would set σ by the distance walked rather than by the body's motion.
    """
    W = points_2d - points_2d.mean(axis=1, keepdims=True)
    return float((W.max(axis=0) - W.min(axis=0)).max())


def _corrupt(clean, rng_noise, rng_occ, noise_pct, occlusion, occlude_idx=None):
    T, J = clean.shape[:2]
    sigma = noise_pct / 100.0 * _max_range_of_motion(clean)
    noisy = clean + sigma * rng_noise.standard_normal(clean.shape)
    conf = np.ones((T, J))
    # Rank by one uniform draw per entry: the p-set of a seed is nested in every larger p-set.
    n_occ = int(round(occlusion * T * J))
    if n_occ:
        order = np.argsort(rng_occ.random(T * J), kind="stable")
        conf.reshape(-1)[order[:n_occ]] = 0.0
    if occlude_idx:
        conf[:, occlude_idx] = 0.0
    noisy[conf == 0] = np.nan
    return noisy, conf, sigma


def corrupt_keypoints(keypoints_2d: np.ndarray, *, seed: int, noise_pct: float = 0.0,
                      occlusion: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Noise and random occlusion of existing 2D keypoints ``(T, J, 2)`` exactly as
    :func:`simulate_observations` applies them (same seed streams, same σ rule), e.g. for
    Human3.6M ground-truth projections through the real cameras.

    Returns ``(keypoints_2d with NaN where missing, confidence (T, J))``.
    """
    W = np.asarray(keypoints_2d, dtype=np.float64)
    if W.ndim != 3 or W.shape[-1] != 2:
        raise ValueError(f"corrupt_keypoints: expected (T, J, 2), got {W.shape}")
    if not 0.0 <= occlusion < 1.0 or noise_pct < 0:
        raise ValueError("corrupt_keypoints: occlusion must be in [0, 1) and noise_pct >= 0")
    _, rng_noise, rng_occ = (np.random.default_rng(s) for s in np.random.SeedSequence(int(seed)).spawn(3))
    noisy, conf, _ = _corrupt(W, rng_noise, rng_occ, noise_pct, occlusion)
    return noisy, conf


def simulate_observations(poses_3d: np.ndarray, skeleton: Skeleton, *, seed: int,
                          projection: str = "weak", person_height_px: float = 200.0,
                          distance_m: float = 5.0, noise_pct: float = 0.0, occlusion: float = 0.0,
                          occlude_joints: Sequence[str] | None = None, up_axis: str = "y",
                          azimuth: float | None = None, elevation: float | None = None,
                          drift_deg_per_frame: float | None = None, static: bool = False,
                          image_centre: tuple[float, float] = IMAGE_CENTRE) -> Observation:
    """Project a 3D sequence through a random camera path and corrupt it as PROTOCOLS.md says.

    Steps (all vectorised over frames): camera path (:func:`camera_path`); scale
    ``s = person_height_px / h`` with ``h`` the 95th percentile over frames of the vertical extent
    of the pose (m); projection; noise N(0, σ²) with ``σ = noise_pct / 100 *`` the largest 2D range
    of motion of any joint (Sec. 4.1.6.8, on the noise-free per-frame-centred 2D); occlusion.

    Projection:
        * ``'weak'``: ``x = s [r1; r2] (X - c) + image_centre`` with ``c`` the mean root position
          over the sequence, so the root sits near the image centre plus its projected global
          motion.  ``keypoints_2d_clean == weak_perspective_project(poses_3d, cameras, translations)``.
        * ``'perspective'``: a pinhole camera whose centre orbits ``c`` at ``distance_m``, focal
          length ``f = s * distance_m`` px (so the person is again ``person_height_px`` tall at that
          distance); ``cameras`` is then its weak-perspective approximation ``(f / distance) [r1; r2]``.

    Occlusion:
        * ``occlusion = p``: exactly ``round(p T J)`` random (frame, joint) entries are missing.
        * ``occlude_joints``: these joints are missing in *every* frame (structured occlusion, one
          arm as in Fig. 4.15: ``occlude_joints=arm_joint_names(skeleton, 'left')``).  A joint that
          is never observed is rejected by :func:`monocap.methods.base.check_observations`; a
          method that supports this case must say so and take the mask/skeleton into account
          (e.g. reconstruct it from its prior), so callers pass the confidence on explicitly.
        Missing entries get confidence 0 and NaN coordinates (so that no method can use them
        by accident).

    Args:
        poses_3d: ``(T, J, 3)`` metres, world frame with ``up_axis`` up.
        skeleton: the poses' skeleton (J joints; its root defines ``poses_cam``).
        seed: integer seed; the same seed gives bit-identical output.
        noise_pct: k in percent (PROTOCOLS: 0, 5, 10, 20).
        occlusion: fraction p in [0, 1) (PROTOCOLS: 0, 0.05, 0.1, 0.2).
        azimuth, elevation, drift_deg_per_frame, static: passed to :func:`camera_path`.
    Returns:
        an :class:`Observation`.

    Example:
        >>> from monocap.skeleton import get_skeleton
        >>> sk = get_skeleton("h36m17")
        >>> poses = np.random.default_rng(0).normal(size=(10, 17, 3)) * 0.3
        >>> obs = simulate_observations(poses, sk, seed=0, noise_pct=5, occlusion=0.1)
        >>> obs.keypoints_2d.shape, int((obs.confidence == 0).sum()), obs.seed
        ((10, 17, 2), 17, 0)
    """
    X = np.asarray(poses_3d, dtype=np.float64)
    J = skeleton.num_joints
    if X.ndim != 3 or X.shape[-1] != 3 or X.shape[1] != J:
        raise ValueError(f"simulate_observations: poses_3d must be (T, {J}, 3) for skeleton {skeleton.name!r}, "
                         f"got {X.shape}")
    if X.shape[0] < 1 or not np.isfinite(X).all():
        raise ValueError("simulate_observations: poses_3d must have at least one frame and only finite values")
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"simulate_observations: seed must be a non-negative integer, got {seed!r}")
    if projection not in ("weak", "perspective"):
        raise ValueError(f"simulate_observations: projection must be 'weak' or 'perspective', got {projection!r}")
    if up_axis not in ("y", "z"):
        raise ValueError(f"simulate_observations: up_axis must be 'y' or 'z', got {up_axis!r}")
    if not 0.0 <= occlusion < 1.0:
        raise ValueError(f"simulate_observations: occlusion must be a fraction in [0, 1), got {occlusion}")
    if noise_pct < 0 or person_height_px <= 0 or distance_m <= 0:
        raise ValueError("simulate_observations: noise_pct must be >= 0, person_height_px and distance_m > 0")
    T = X.shape[0]
    seed = int(seed)
    rng_cam, rng_noise, rng_occ = (np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(3))

    # Everything below works in a Y-up frame; A maps the input frame into it.
    A = _Z_TO_Y_UP if up_axis == "z" else np.eye(3)
    Xy = X @ A.T
    extent = Xy[..., 1].max(-1) - Xy[..., 1].min(-1)
    height_m = float(np.percentile(extent, 95))
    if height_m <= 1e-6:
        raise ValueError(f"simulate_observations: the poses have no vertical extent along {up_axis!r}; "
                         f"check up_axis")
    s = person_height_px / height_m

    az, el, dr = _draw_angles(T, rng_cam, azimuth, elevation, drift_deg_per_frame, static)
    R_y = camera_rotations(az + dr * np.arange(T), np.full(T, el))         # (T, 3, 3), Y-up world
    R = R_y @ A                                                            # for the input frame
    K = s * R[:, :2]                                                       # (T, 2, 3)
    root = X[:, skeleton.root]                                             # (T, 3)
    c = root.mean(0)
    centre = np.asarray(image_centre, dtype=np.float64).reshape(2)
    t = centre - (K @ c)                                                   # (T, 2)

    params: dict = dict(projection=projection, person_height_px=float(person_height_px), height_m=height_m,
                        scale_px_per_m=s, azimuth_deg=az, elevation_deg=el, drift_deg_per_frame=dr,
                        static=bool(static), up_axis=up_axis, image_centre=tuple(centre.tolist()),
                        noise_pct=float(noise_pct), occlusion=float(occlusion),
                        occlude_joints=None if occlude_joints is None else list(occlude_joints))
    if projection == "weak":
        clean = weak_perspective_project(X, K, t)
    else:
        focal = s * distance_m
        Xc = (X - c) @ np.swapaxes(R, -1, -2)
        Xc[..., 2] += distance_m
        if Xc[..., 2].min() < 0.1:
            raise ValueError(f"simulate_observations: with distance_m={distance_m} the person comes within "
                             f"0.1 m of (or behind) the camera (global motion up to "
                             f"{np.linalg.norm(root - c, axis=-1).max():.2f} m); use a larger distance_m")
        clean = perspective_project(Xc, (focal, focal), centre)
        params.update(distance_m=float(distance_m), focal_px=focal)

    occ_idx = [skeleton.index(n) for n in occlude_joints] if occlude_joints else None
    noisy, conf, sigma = _corrupt(clean, rng_noise, rng_occ, noise_pct, occlusion, occ_idx)
    params["sigma_px"] = sigma
    params["occluded_fraction"] = float(1.0 - conf.mean())

    poses_cam = (X - root[:, None]) @ np.swapaxes(R, -1, -2)
    return Observation(keypoints_2d=noisy, confidence=conf, cameras=K, translations=t, rotations=R,
                       poses_cam=poses_cam, keypoints_2d_clean=clean, skeleton=skeleton, seed=seed,
                       params=params)
