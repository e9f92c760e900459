"""What every reconstruction method takes and returns.

A method is a function ``reconstruct_<name>(keypoints_2d, skeleton, confidence=None, **options)``
returning a :class:`Reconstruction`.  :func:`check_observations` is the one place where user
input is validated, so that every method rejects bad input with the same clear messages.
"""
from __future__ import annotations

import contextlib
import functools
import os
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any, ParamSpec, TypeVar

import numpy as np
from numpy.typing import ArrayLike

from ..errors import InputError
from ..observations import Observations, validate_keypoints
from ..skeleton import Skeleton

__all__ = ["Reconstruction", "check_observations", "InputError", "single_blas_thread", "single_thread_environment",
           "unobserved_joints", "THREAD_VARS"]

#: the environment variables that fix BLAS / OpenMP thread pools when a process starts
THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")

_P = ParamSpec("_P")
_R = TypeVar("_R")


@contextlib.contextmanager
def single_thread_environment() -> Iterator[None]:
    """Set :data:`THREAD_VARS` to 1 for processes started inside the block (a spawned worker reads
    them before it imports numpy or torch), and restore them after."""
    saved = {k: os.environ.get(k) for k in THREAD_VARS}
    os.environ.update({k: "1" for k in THREAD_VARS})
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def single_blas_thread(fn: Callable[_P, _R]) -> Callable[_P, _R]:
    """Run ``fn`` with BLAS limited to one thread (threadpoolctl).

    The methods' matrices are tiny (a 48 x 48 ``eigh`` takes 0.4 ms on one OpenBLAS thread and
    16 ms with OpenBLAS's default threading on a 2-core machine); batch work is parallelised by
    processes instead (``monocap.bench.common.parallel_map``).
    """
    @functools.wraps(fn)
    def wrapper(*args: _P.args, **kwargs: _P.kwargs) -> _R:
        try:
            from threadpoolctl import threadpool_limits
        except ImportError:  # a speed-up only
            return fn(*args, **kwargs)
        with threadpool_limits(limits=1, user_api="blas"):
            return fn(*args, **kwargs)
    return wrapper


@dataclass
class Reconstruction:
    """Result of a reconstruction.

    Attributes:
        poses_3d: ``(T, J, 3)`` root-relative 3D poses in the camera-aligned frame (the frame in
            which ``cameras`` project them), in the unit of the method's prior (metres for the
            built-in human mean poses; the scale of a monocular reconstruction is arbitrary).
        cameras: ``(T, 2, 3)`` weak-perspective cameras (scale x two rotation rows).
        translations: ``(T, 2)`` image translations, so ``x_2d = poses_3d @ K^T + t``.
        skeleton: the skeleton of ``poses_3d``.
        diagnostics: per-iteration objective/reprojection error, timings, options.
    """

    poses_3d: np.ndarray
    cameras: np.ndarray
    translations: np.ndarray
    skeleton: Skeleton
    diagnostics: dict[str, Any] = field(default_factory=dict)

    @property
    def poses_camera(self) -> np.ndarray:
        """``(T, J, 3)`` poses rotated into each frame's camera coordinates (x right, y down as the
        image, z = r1 x r2), still root-relative — what Protocol-I MPJPE compares."""
        from ..camera import camera_rotation
        R = camera_rotation(self.cameras)
        return self.poses_3d @ np.swapaxes(R, -1, -2)

    def reprojection(self) -> np.ndarray:
        from ..camera import weak_perspective_project
        return weak_perspective_project(self.poses_3d, self.cameras, self.translations)


def check_observations(keypoints_2d: ArrayLike | Observations, skeleton: Skeleton,
                       confidence: ArrayLike | None = None, *,
                       min_frames: int = 2, name: str = "keypoints_2d",
                       allow_unobserved: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Validate ``(T, J, 2)`` keypoints and ``(T, J)`` confidence against ``skeleton`` (or take
    both from :class:`~monocap.observations.Observations`; :func:`~monocap.observations.validate_keypoints`).

    Non-finite coordinates are an error unless their confidence is 0 (then they are treated as
    missing and zeroed).  A joint missing in every frame is an error unless ``allow_unobserved``
    (methods that take the joint from a prior, e.g. a network's output, can do without it).  Returns float64 ``(W, mask)`` with ``mask`` in [0, 1].
    """
    if isinstance(keypoints_2d, Observations):
        obs = keypoints_2d
        if obs.skeleton.joints != skeleton.joints:
            raise InputError(f"{name}: the observations are on skeleton {obs.skeleton.name!r}, the method was "
                             f"given {skeleton.name!r}; convert them first (Observations.converted)")
        W, m = np.array(obs.keypoints_2d), np.array(obs.confidence)          # checked when they were made
    else:
        W, m = validate_keypoints(keypoints_2d, skeleton, confidence, name=name)
    if W.shape[0] < min_frames:
        raise InputError(f"{name}: {W.shape[0]} frame(s); this method needs at least {min_frames}")
    W = np.where(m[..., None] > 0, W, 0.0)
    W = np.nan_to_num(W)
    never = np.flatnonzero((m > 0).sum(0) == 0)
    if never.size and not allow_unobserved:
        raise InputError(f"{name}: joint(s) {', '.join(repr(skeleton.joints[j]) for j in never)} missing in every "
                         f"frame; use a skeleton without them or provide observations")
    few = np.flatnonzero((m > 0).sum(1) < 2)
    if few.size == W.shape[0]:
        raise InputError(f"{name}: every frame has fewer than 2 visible joints")
    vis = m > 0
    n = np.maximum(vis.sum(1), 1)[:, None]
    centre = (W * vis[..., None]).sum(1) / n
    spread = (((W - centre[:, None]) ** 2).sum(-1) * vis).sum(1)
    if not (spread > 1e-18 * max(float(np.abs(W).max()), 1.0) ** 2).any():
        raise InputError(f"{name}: in every frame the visible joints lie on one point; there is no pose to lift")
    return W, m


def unobserved_joints(mask: ArrayLike, skeleton: Skeleton) -> list[str]:
    """Names of the joints with confidence 0 in every frame of ``mask (T, J)``: a method that accepts
    them (``allow_unobserved``) fills them from its prior; they are not scored as observed."""
    return [skeleton.joints[j] for j in np.flatnonzero((np.asarray(mask) > 0).sum(0) == 0)]
