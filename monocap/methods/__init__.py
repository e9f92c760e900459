"""Reconstruction methods.  Each takes ``(keypoints_2d, skeleton, confidence=None, **options)`` and
returns a :class:`~monocap.methods.base.Reconstruction`; :data:`METHODS` maps CLI names to them (the
sequence methods; every name, the learned lifters too, is in :data:`monocap.registry.METHODS`), and
:data:`OPTIONS` to the dataclasses of the options a user sets (:mod:`monocap.options`)."""
from collections.abc import Callable

from ..errors import InputError
from .base import Reconstruction, check_observations
from .baselines import reconstruct_mean_depth, reconstruct_mean_pose
from .kcs import KCSOptions, reconstruct_kcs
from .nrsfm import reconstruct_akhter_dct, reconstruct_bregler, reconstruct_dai
from .pca import (PCAAutoOptions, PCAOptions, PCAPeriodicOptions, PCAStylesOptions, reconstruct_pca,
                  reconstruct_pca_auto, reconstruct_pca_periodic, reconstruct_pca_styles)

METHODS: dict[str, Callable[..., Reconstruction]] = {
    "kcs": reconstruct_kcs,
    "mean-pose": reconstruct_mean_pose,
    "mean-depth": reconstruct_mean_depth,
    "pca": reconstruct_pca,
    "pca-periodic": reconstruct_pca_periodic,
    "bregler": reconstruct_bregler,
    "akhter-dct": reconstruct_akhter_dct,
    "dai": reconstruct_dai,
    "pca-auto": reconstruct_pca_auto,
    "pca-styles": reconstruct_pca_styles,
}
#: method name -> the dataclass of the options a user may set (monocap.options; the command line builds
#: its flags from these); a method not listed takes none
OPTIONS: dict[str, type] = {"kcs": KCSOptions, "pca": PCAOptions, "pca-periodic": PCAPeriodicOptions,
                            "pca-auto": PCAAutoOptions, "pca-styles": PCAStylesOptions}

__all__ = ["InputError", "Reconstruction", "check_observations", "reconstruct_kcs", "reconstruct_mean_pose",
           "reconstruct_mean_depth", "reconstruct_pca",
           "reconstruct_pca_periodic", "reconstruct_pca_auto", "reconstruct_pca_styles", "reconstruct_bregler",
           "reconstruct_akhter_dct", "reconstruct_dai", "METHODS", "OPTIONS", "KCSOptions", "PCAOptions",
           "PCAPeriodicOptions", "PCAAutoOptions", "PCAStylesOptions"]
