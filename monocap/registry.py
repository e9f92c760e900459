"""Every ``--method`` name of ``monocap reconstruct``, ``demo``, ``lift`` and the benchmarks, in one
place above the sequence methods (:data:`monocap.methods.METHODS`, no learned model) and the learned
single-frame lifters (:mod:`monocap.lifters`, above :mod:`monocap.repnet` and
:mod:`monocap.supervised`), so that neither reaches up to the other.  Each method takes
``(keypoints_2d, skeleton, confidence=None, **options)`` and returns a
:class:`~monocap.methods.base.Reconstruction`.

:func:`reconstruct` runs one on :class:`~monocap.observations.Observations`.

Importing this module imports no torch: the lifters import it when they are called.
"""
from __future__ import annotations

from collections.abc import Callable
from typing import Any

from .errors import InputError
from .methods.base import Reconstruction
from .observations import Observations
from .lifters import reconstruct_repnet, reconstruct_supervised
from .methods import METHODS as SEQUENCE_METHODS

__all__ = ["LIFTERS", "METHODS", "SEQUENCE_METHODS", "get_method", "reconstruct"]

#: the learned single-frame lifters (each frame on its own; ``model=`` a lifter file)
LIFTERS: dict[str, Callable] = {"repnet": reconstruct_repnet, "supervised": reconstruct_supervised}
#: every method name -> its function
METHODS: dict[str, Callable] = {**SEQUENCE_METHODS, **LIFTERS}


def get_method(name: str) -> Callable:
    """The method called ``name``; InputError naming the choices for an unknown one."""
    try:
        return METHODS[name]
    except KeyError:
        raise InputError(f"unknown method {name!r}; choose from {', '.join(sorted(METHODS))}") from None


def reconstruct(observations: Observations, method: str = "kcs", **options: Any) -> Reconstruction:
    """3D of ``observations`` with the method called ``method`` and its keyword ``options``
    (e.g. ``basis="walk"`` for the pca methods; :data:`monocap.methods.OPTIONS` lists them).

    Example:
        >>> from monocap.data import demo_walk
        >>> from monocap.simulate import simulate_observations
        >>> P, sk = demo_walk()
        >>> rec = reconstruct(simulate_observations(P, sk, seed=0).observations, "pca", basis="walk")
        >>> rec.poses_3d.shape
        (90, 17, 3)
    """
    if not isinstance(observations, Observations):
        raise InputError(f"reconstruct: expected monocap.Observations (Observations.from_arrays(keypoints, skeleton)), "
                         f"got {type(observations).__name__}")
    return get_method(method)(observations.keypoints_2d, observations.skeleton, observations.confidence, **options)
