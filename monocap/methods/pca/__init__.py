"""Thesis Sec. 4.1: temporal NRSfM with a learned pose basis, in three parts.

* :mod:`.basis` -- the base poses: PCA of mocap poses in the canonical frame, the shipped
  walk / run / jump bases, their file format (``monocap basis fit``);
* :mod:`.reconstruct` -- the reconstruction: per-frame weak-perspective cameras with the flip
  regulariser, per-frame coefficients with the bone-length-variance regulariser (Eq. 4.10);
* :mod:`.periodic` -- periodic (sine) coefficients (Sec. 4.1.3);
* :mod:`.styles` -- a mixture over styles (one basis per training person, the best-reprojecting
  one kept: ``pca-styles``);
* :mod:`.classify` -- motion classification (Sec. 4.1.6.9): periodic / non-periodic segments from
  the periodic model's 2D error, and ``pca-auto``, which reconstructs each with its model.
"""
from .basis import SHIPPED_BASES, PoseBasis, fit_basis, load_basis, save_basis
from .classify import PCAAutoOptions, classify_motion, reconstruct_pca_auto
from .periodic import PCAPeriodicOptions, periodic_coefficients, periodic_init, reconstruct_pca_periodic
from .reconstruct import PCAOptions, reconstruct_pca
from .styles import PCAStylesOptions, StyleBases, fit_style_bases, load_style_bases, reconstruct_pca_styles, save_style_bases

__all__ = ["PoseBasis", "fit_basis", "load_basis", "save_basis", "SHIPPED_BASES", "reconstruct_pca",
           "reconstruct_pca_periodic", "reconstruct_pca_auto", "classify_motion", "periodic_init",
           "periodic_coefficients", "PCAOptions", "PCAPeriodicOptions", "PCAAutoOptions", "PCAStylesOptions",
           "StyleBases", "fit_style_bases", "load_style_bases", "save_style_bases", "reconstruct_pca_styles"]
