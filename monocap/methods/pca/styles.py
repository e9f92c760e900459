"""A mixture over styles for Sec. 4.1's non-periodic model: one pose basis per training person (and
the pooled basis of them all); a sequence is reconstructed with each, and the one whose
reconstruction reprojects best onto the 2D is kept.

Why: a PCA basis pooled over many people (the shipped ``walk`` basis) models the average of their
styles; a person it never saw walks like some of them more than like the average.  Picking among
per-person bases by the 2D residual is the thesis's own selection rule (the motion classes of
Sec. 4.1.6.9 are chosen by reprojection error) applied to styles.  All candidates have the same
number of base poses, so a lower residual is not bought with more freedom.

Measured on people the bases never saw (leave-one-subject-out, ``monocap bench unseen``): see
``docs/bench_unseen.md``.  The cost is one non-periodic reconstruction per style.

A style set (:class:`StyleBases`) is one ``.npz``: ``names (M,)``, ``means (M, J, 3)``,
``components (M, k, J, 3)``, ``explained_variance (M, k)``, ``total_variance (M,)``, ``skeleton``;
read without pickle.  The shipped ``walk-styles`` (``monocap/data/styles_walk.npz``, built by
``tools/make_bases.py``) has the pooled ``walk`` basis and one k = 6 basis per CMU subject of
``cmu/bvh`` other than 35.
"""
from __future__ import annotations

import os
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from ...errors import InputError
from ...io.atomic import atomic_write
from ...options import count, non_negative, option
from ...skeleton import Skeleton
from ..base import Reconstruction, check_observations
from .basis import PoseBasis, check_basis_skeleton, fit_basis
from .reconstruct import BETA_HELP, reconstruct_pca

__all__ = ["StyleBases", "PCAStylesOptions", "fit_style_bases", "save_style_bases", "load_style_bases",
           "reconstruct_pca_styles", "SHIPPED_STYLES", "POOLED"]

#: Style sets shipped in ``monocap/data`` (``styles_<name>.npz`` for ``<name>-styles``).
SHIPPED_STYLES = ("walk-styles",)
#: The name of the pooled basis in a style set.
POOLED = "all"


@dataclass(frozen=True, eq=False)
class StyleBases:
    """Named pose bases of one skeleton, all with the same number of base poses."""

    names: tuple[str, ...]
    bases: tuple[PoseBasis, ...]

    def __post_init__(self) -> None:
        names, bases = tuple(str(n) for n in self.names), tuple(self.bases)
        if not bases or len(names) != len(bases) or len(set(names)) != len(names):
            raise InputError(f"StyleBases: need one unique name per basis, got {len(names)} names for "
                             f"{len(bases)} bases")
        sk, k = bases[0].skeleton, bases[0].k
        for n, b in zip(names, bases):
            if b.k != k or b.skeleton.joints != sk.joints or b.skeleton.parents != sk.parents:
                raise InputError(f"StyleBases: style {n!r} has k={b.k} on {b.skeleton.name!r}; every style "
                                 f"needs k={k} on {sk.name!r}")
        object.__setattr__(self, "names", names)
        object.__setattr__(self, "bases", bases)

    @property
    def skeleton(self) -> Skeleton:
        return self.bases[0].skeleton

    @property
    def k(self) -> int:
        return self.bases[0].k

    def without(self, *names: str) -> StyleBases:
        """The set without the styles ``names`` (e.g. a test person's own)."""
        keep = [i for i, n in enumerate(self.names) if n not in names]
        return StyleBases(tuple(self.names[i] for i in keep), tuple(self.bases[i] for i in keep))

    def __repr__(self) -> str:
        return f"StyleBases(skeleton={self.skeleton.name!r}, k={self.k}, styles={len(self.names)})"


def fit_style_bases(groups: Mapping[str, Sequence[np.ndarray]], skeleton: Skeleton, k: int = 6, *,
                    pooled: bool = True) -> StyleBases:
    """One :func:`~monocap.methods.pca.basis.fit_basis` basis per group (e.g. per person: ``{name:
    [their sequences]}``) and, with ``pooled``, one of all groups together named :data:`POOLED`."""
    if not groups:
        raise InputError("fit_style_bases: no groups of training sequences given")
    if pooled and POOLED in groups:
        raise InputError(f"fit_style_bases: {POOLED!r} is the pooled basis's name; rename that group")
    names, bases = [], []
    if pooled:
        names.append(POOLED)
        bases.append(fit_basis([s for seqs in groups.values() for s in seqs], skeleton, k,
                               sources=[f"{g}/{i}" for g, seqs in groups.items() for i in range(len(seqs))]))
    for g, seqs in groups.items():
        names.append(str(g))
        bases.append(fit_basis(list(seqs), skeleton, k, sources=[f"{g}/{i}" for i in range(len(seqs))]))
    return StyleBases(tuple(names), tuple(bases))


def save_style_bases(styles: StyleBases, path: str | os.PathLike) -> Path:
    """Write ``styles`` to ``path`` (``.npz``, compressed, atomically)."""
    from ...io.npz import _skeleton_string
    sk_text, _ = _skeleton_string(styles.skeleton, f"save_style_bases({str(path)!r})")
    arrays = {"names": np.asarray(styles.names, dtype=str),
              "means": np.stack([b.mean for b in styles.bases]),
              "components": np.stack([b.components for b in styles.bases]),
              "explained_variance": np.stack([b.explained_variance for b in styles.bases]),
              "total_variance": np.asarray([b.total_variance for b in styles.bases]),
              "skeleton": np.asarray(sk_text)}
    return atomic_write(path, lambda fh: np.savez_compressed(fh, **arrays))  # type: ignore[arg-type]


def load_style_bases(path_or_name: str | os.PathLike | StyleBases) -> StyleBases:
    """A style set from an ``.npz`` written by :func:`save_style_bases`, or a shipped one by name
    (``'walk-styles'``); InputError naming the file for anything else."""
    if isinstance(path_or_name, StyleBases):
        return path_or_name
    from ...io.npz import _read_arrays, _resolve
    name = str(path_or_name)
    if name in SHIPPED_STYLES and not Path(name).exists():
        ref = resources.files("monocap.data").joinpath(f"styles_{name.removesuffix('-styles')}.npz")
        with resources.as_file(ref) as p:
            if not Path(p).exists():
                raise InputError(f"shipped style set {name!r} is missing from the package (run tools/make_bases.py)")
            return _load(Path(p), f"shipped style set {name!r}", _read_arrays, _resolve)
    p = Path(path_or_name)
    if not p.exists():
        raise InputError(f"style set {name!r}: no such file, and not a shipped one ({', '.join(SHIPPED_STYLES)})")
    return _load(p, str(p), _read_arrays, _resolve)


def _load(p: Path, where: str, _read_arrays, _resolve) -> StyleBases:
    raw = _read_arrays(p)
    keys = ("names", "means", "components", "explained_variance", "total_variance", "skeleton")
    missing = [k for k in keys if k not in raw]
    if missing:
        raise InputError(f"{where}: not a style set (missing {', '.join(missing)}); write one with "
                         f"monocap.methods.pca.styles.save_style_bases")
    skeleton = _resolve(str(np.asarray(raw["skeleton"]).item()), where)
    names = [str(n) for n in np.asarray(raw["names"]).reshape(-1)]
    M = len(names)
    try:
        if not (len(raw["means"]) == len(raw["components"]) == len(raw["explained_variance"])
                == len(raw["total_variance"]) == M):
            raise ValueError(f"{M} names but arrays of other lengths")
        bases = tuple(PoseBasis(raw["means"][i], raw["components"][i], raw["explained_variance"][i], skeleton,
                                (), float(raw["total_variance"][i])) for i in range(M))
        return StyleBases(tuple(names), bases)
    except InputError as e:
        raise InputError(f"{where}: {e.args[0]}") from None
    except (TypeError, ValueError, IndexError) as e:
        raise InputError(f"{where}: bad style set ({e})".splitlines()[0]) from None


@dataclass(frozen=True)
class PCAStylesOptions:
    """The options of :func:`reconstruct_pca_styles` a user sets (``monocap reconstruct --method pca-styles``)."""
    styles: str = option("walk-styles", "style set: walk-styles (shipped) or a file of save_style_bases")
    beta: float = option(3.0, BETA_HELP, type=non_negative)
    iterations: int = option(20, "camera/coefficient alternations per style, at most", type=count)
    gamma: float = option(0.3, "camera flip regulariser, Eq. 4.12", type=non_negative)


def reconstruct_pca_styles(keypoints_2d: np.ndarray, skeleton: Skeleton, confidence: np.ndarray | None = None, *,
                           styles: StyleBases | str = "walk-styles", beta: float = 3.0, gamma: float = 0.3,
                           iterations: int = 20) -> Reconstruction:
    """Sec. 4.1 non-periodic reconstruction (:func:`~monocap.methods.pca.reconstruct.reconstruct_pca`)
    with each style's basis; returns the one with the lowest RMS reprojection error (px, visible joints).

    Diagnostics: those of the chosen reconstruction, with ``method`` ``"pca-styles"``, ``style`` (its
    name), ``style_reprojection_px`` (``{style: RMS px}`` of every style) and ``runtime_s`` (all styles).
    """
    t0 = time.perf_counter()
    W, m = check_observations(keypoints_2d, skeleton, confidence)
    styles = load_style_bases(styles)
    check_basis_skeleton(styles.bases[0], skeleton)
    best, best_err, errs = None, np.inf, {}
    vis = m > 0
    for name, basis in zip(styles.names, styles.bases):
        rec = reconstruct_pca(W, skeleton, m, basis=basis, beta=beta, gamma=gamma, iterations=iterations)
        err = float(np.sqrt(np.mean(((rec.reprojection() - W) ** 2).sum(-1)[vis])))
        errs[name] = err
        if err < best_err:
            best, best_err = (name, rec), err
    assert best is not None                            # StyleBases has at least one style
    name, rec = best
    rec.diagnostics.update(method="pca-styles", style=name, style_reprojection_px=errs,
                           runtime_s=time.perf_counter() - t0)
    return rec
