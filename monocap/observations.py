"""What every reconstruction method takes: the 2D keypoints of one person over frames.

:class:`Observations` holds them with **one missing-joint convention**: ``confidence`` 0 marks a
missing joint, and a missing joint's coordinates are NaN (never a point at the image origin); a
visible joint has finite coordinates.  The readers hand them out
(:func:`monocap.io.npz.load_observations`, :meth:`monocap.io.keypoints.Keypoints2D.observations`,
:attr:`monocap.simulate.Observation.observations`), :func:`monocap.registry.reconstruct` takes
them, and :func:`validate_keypoints` is the one place where keypoint arrays are checked (the
methods' :func:`monocap.methods.base.check_observations` calls it).

Example:
    >>> import numpy as np
    >>> W = np.zeros((3, 17, 2)); W[:, :, 0] = np.arange(17); W[1, 4] = np.nan
    >>> obs = Observations.from_arrays(W, "h36m17")
    >>> obs.num_frames, float(obs.confidence[1, 4]), bool(np.isnan(obs.keypoints_2d[1, 4]).all())
    (3, 0.0, True)
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from .errors import InputError
from .skeleton import Skeleton, convert, get_skeleton

__all__ = ["Observations", "validate_keypoints"]


def validate_keypoints(keypoints_2d: ArrayLike, skeleton: Skeleton, confidence: ArrayLike | None = None, *,
                       name: str = "keypoints_2d") -> tuple[np.ndarray, np.ndarray]:
    """Check ``(T, J, 2)`` keypoints and ``(T, J)`` confidence against ``skeleton``: float64 copies
    ``(W, confidence)``, ``confidence`` all 1 when None.

    Raises:
        InputError: a wrong shape, a joint count that is not the skeleton's, confidence outside
            [0, 1], or a non-finite coordinate whose confidence is not 0.
    """
    W = np.array(keypoints_2d, dtype=np.float64)
    J = skeleton.num_joints
    if W.ndim != 3 or W.shape[-1] != 2:
        raise InputError(f"{name}: expected shape (frames, joints, 2), got {W.shape}")
    if W.shape[1] != J:
        raise InputError(f"{name}: {W.shape[1]} joints per frame, but skeleton {skeleton.name!r} has {J} "
                         f"({', '.join(skeleton.joints)}); pick the matching --skeleton or convert the keypoints")
    if confidence is None:
        m = np.ones(W.shape[:2])
    else:
        m = np.array(confidence, dtype=np.float64)
        if m.shape != W.shape[:2]:
            raise InputError(f"confidence: expected shape {W.shape[:2]} to match {name}, got {m.shape}")
        if not np.isfinite(m).all() or (m < 0).any() or (m > 1).any():
            raise InputError("confidence: values must be finite and in [0, 1] (0 = missing joint)")
    bad = ~np.isfinite(W).all(-1) & (m > 0)
    if bad.any():
        t, j = np.argwhere(bad)[0]
        raise InputError(f"{name}: {int(bad.sum())} non-finite coordinate(s) (first: frame {t}, joint {j} "
                         f"{skeleton.joints[j]!r}); set their confidence to 0 to mark them missing")
    return W, m


@dataclass(frozen=True)
class Observations:
    """2D keypoints of one person over ``T`` frames on ``skeleton``'s joints.

    Attributes:
        keypoints_2d: ``(T, J, 2)`` pixels, x right, y down; NaN exactly where ``confidence`` is 0.
        confidence: ``(T, J)`` in [0, 1]; 0 = missing.
        skeleton: the joints (a :class:`~monocap.skeleton.Skeleton`, with its own facts).
        fps: frames per second, None when unknown (photos).

    Build one with :meth:`from_arrays` (which also takes a skeleton name and marks non-finite
    coordinates missing); the constructor checks its arguments and applies the convention.
    """

    keypoints_2d: np.ndarray
    confidence: np.ndarray
    skeleton: Skeleton
    fps: float | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.skeleton, Skeleton):
            raise InputError(f"Observations: skeleton must be a Skeleton (Observations.from_arrays takes a name), "
                             f"got {type(self.skeleton).__name__}")
        W, m = validate_keypoints(self.keypoints_2d, self.skeleton, self.confidence)
        W[m <= 0] = np.nan
        W.setflags(write=False)
        m.setflags(write=False)
        object.__setattr__(self, "keypoints_2d", W)
        object.__setattr__(self, "confidence", m)
        if self.fps is not None and not (np.isfinite(self.fps) and self.fps > 0):
            raise InputError(f"Observations: fps must be a positive number or None, got {self.fps!r}")

    @classmethod
    def from_arrays(cls, keypoints_2d: ArrayLike, skeleton: Skeleton | str, confidence: ArrayLike | None = None,
                    fps: float | None = None) -> Observations:
        """Observations of ``(T, J, 2)`` keypoints on ``skeleton`` (a Skeleton or a built-in name).
        Without ``confidence`` every finite joint is visible and a non-finite one missing; with it,
        a joint is missing where it is 0 (a non-finite coordinate with confidence > 0 is an error)."""
        sk = get_skeleton(skeleton) if isinstance(skeleton, str) else skeleton
        W = np.asarray(keypoints_2d, dtype=np.float64)
        if confidence is None:          # (a W of the wrong shape is refused by the constructor)
            confidence = np.isfinite(W).all(-1).astype(np.float64) if W.ndim else np.ones(0)
        return cls(W, np.asarray(confidence), sk, None if fps is None else float(fps))

    @property
    def num_frames(self) -> int:
        return int(self.keypoints_2d.shape[0])

    @property
    def visible(self) -> np.ndarray:
        """``(T, J)`` bool: confidence > 0."""
        return self.confidence > 0

    def converted(self, skeleton: Skeleton | str) -> Observations:
        """The same observations on another built-in skeleton (:func:`monocap.skeleton.convert`;
        a joint the source does not have is missing)."""
        target = get_skeleton(skeleton) if isinstance(skeleton, str) else skeleton
        if target.joints == self.skeleton.joints:
            return self
        try:
            W, m = convert(np.nan_to_num(self.keypoints_2d), self.skeleton.name, target.name, self.confidence)
        except KeyError as e:
            raise InputError(f"cannot convert {self.skeleton.name!r} keypoints to {target.name!r}: "
                             f"{e.args[0] if e.args else e}") from None
        return Observations(W, m, target, self.fps)
