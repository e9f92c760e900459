"""Learned linear pose bases (thesis Sec. 4.1.1, Eq. 4.1; learning: Sec. 4.1.6.1).

A pose is ``X = Q_0 + sum_l theta_l Q_l`` (Eq. 4.1; rows ``(J, 3)`` here, the thesis writes
``4 x a`` homogeneous columns): ``Q_0`` is the mean pose of the training set and ``Q_1..Q_k`` the
first ``k`` principal directions of the training poses.  Before the PCA each training pose is
made root-relative and turned about the vertical axis so that its hip line (right -> left) points
along +X -- the canonical frame of the built-in mean poses (``tools/make_mean_poses.py``):
**Y up, facing +Z, the person's left at +X**, metres.  A reconstruction's per-frame camera then
carries the person's heading, and the basis only has to model the body's deformation.

Components are unit vectors in ``R^{3J}`` (``components.reshape(k, -1)`` has orthonormal rows), so
``theta_l`` is in metres and ``explained_variance[l]`` (m^2) is the variance of ``theta_l`` over
the training poses.

A basis also carries ``prior`` (m^2, default 0): the weight of a Gaussian prior on the coefficients,
``prior * sum_l theta_l^2 / explained_variance[l]`` per frame, that the non-periodic reconstruction
adds to Eq. 4.22 unless told otherwise (:func:`monocap.methods.pca.reconstruct.reconstruct_pca`).
0 is the thesis's form (k = 6, unregularised coefficients).  Why: a basis pooled over other people
must have many components to represent a new person (leave-one-subject-out on the CMU walks, true
poses projected onto the basis: 33.0 mm PA-MPJPE at k = 6, 19.6 at k = 15, 8.1 at k = 30), but
from 2D alone the extra components only buy depth errors (k = 20 without a prior: 40.8 mm against
39.5 at k = 6); the prior keeps them at the size the training poses gave them.

Files (``save_basis`` / ``load_basis``) are ``.npz`` archives read without pickle: ``mean`` (J, 3),
``components`` (k, J, 3), ``explained_variance`` (k,), ``total_variance`` (), ``skeleton`` (a
built-in name or skeleton JSON, as in :mod:`monocap.io.npz`), ``sources`` (n,) str, ``prior`` ()
(absent in files written before it: 0).  The shipped
bases ``walk``, ``run`` and ``jump`` (h36m17, k = 6, no prior: the thesis's form) and ``walk-wide``
(the walks of ``walk`` with k = 30 and the coefficient prior :data:`WIDE_PRIOR`: for people the
basis never saw) are in ``monocap/data/basis_*.npz``, built by ``tools/make_bases.py`` from CMU
data, and load by name.
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Sequence

import numpy as np

from ...geometry import rotation_y
from ...io.atomic import atomic_write
from ...errors import InputError
from ...skeleton import Skeleton

__all__ = ["PoseBasis", "fit_basis", "save_basis", "load_basis", "canonical_poses", "SHIPPED_BASES",
           "check_basis_skeleton", "mirror_poses", "fit_wide_basis", "WIDE_PRIOR", "WIDE_K"]

#: Names of the bases shipped in ``monocap/data`` (``basis_<name>.npz``).
SHIPPED_BASES = ("walk", "run", "jump", "walk-wide")
#: Coefficient prior weight (m^2) of the shipped wide basis (``walk-wide``: k = 30), chosen on
#: other subjects' walks (module docstring; docs/bench_unseen.md).
WIDE_PRIOR = 1e-4
#: Base poses of the shipped wide basis.
WIDE_K = 30


@dataclass(frozen=True, eq=False)
class PoseBasis:
    """A mean pose and ``k`` base poses (Eq. 4.1) of one skeleton.

    Attributes:
        mean: ``(J, 3)`` metres, root at the origin, canonical frame (Y up, facing +Z, left +X).
        components: ``(k, J, 3)``, orthonormal as ``(k, 3J)`` rows.
        explained_variance: ``(k,)`` m^2, variance of each coefficient over the training poses.
        skeleton: the joint set of ``mean`` and ``components``.
        sources: where the training poses came from (file names / labels).
        total_variance: total variance (m^2, sum over all ``3J`` directions) of the training
            poses, so ``explained_variance.sum() / total_variance`` is the fraction kept.
        prior: weight (m^2) of the coefficient prior the reconstruction uses by default (module
            docstring); 0 = none (the thesis).
    """

    mean: np.ndarray
    components: np.ndarray
    explained_variance: np.ndarray
    skeleton: Skeleton
    sources: tuple[str, ...] = ()
    total_variance: float = float("nan")
    prior: float = 0.0

    def __post_init__(self) -> None:
        J = self.skeleton.num_joints
        mean = np.asarray(self.mean, dtype=np.float64)
        comps = np.asarray(self.components, dtype=np.float64)
        ev = np.asarray(self.explained_variance, dtype=np.float64).reshape(-1)
        if mean.shape != (J, 3) or not np.isfinite(mean).all():
            raise InputError(f"PoseBasis: mean must be a finite ({J}, 3) array for skeleton "
                             f"{self.skeleton.name!r}, got {mean.shape}")
        if comps.ndim != 3 or comps.shape[1:] != (J, 3) or not np.isfinite(comps).all():
            raise InputError(f"PoseBasis: components must be a finite (k, {J}, 3) array, got {comps.shape}")
        if ev.shape != (comps.shape[0],):
            raise InputError(f"PoseBasis: explained_variance must have {comps.shape[0]} entries, got {ev.shape}")
        for name, a in (("mean", mean), ("components", comps), ("explained_variance", ev)):
            a.setflags(write=False)
            object.__setattr__(self, name, a)
        object.__setattr__(self, "sources", tuple(str(s) for s in self.sources))
        object.__setattr__(self, "total_variance", float(self.total_variance))
        prior = float(self.prior)
        if not (np.isfinite(prior) and prior >= 0):
            raise InputError(f"PoseBasis: prior must be a finite weight >= 0, got {self.prior!r}")
        if prior > 0 and not (ev > 0).all():
            raise InputError("PoseBasis: a coefficient prior needs every explained_variance > 0; truncate the basis "
                             "to its components with variance (--basis-k) or use prior 0")
        object.__setattr__(self, "prior", prior)

    @property
    def k(self) -> int:
        return int(self.components.shape[0])

    def poses(self, coefficients: np.ndarray) -> np.ndarray:
        """Poses ``(..., J, 3)`` of coefficients ``(..., k)`` (Eq. 4.1)."""
        c = np.asarray(coefficients, dtype=np.float64)
        if c.shape[-1:] != (self.k,):
            raise ValueError(f"coefficients: expected (..., {self.k}), got {c.shape}")
        return self.mean + np.einsum("...l,ljd->...jd", c, self.components)

    def coefficients(self, poses: np.ndarray, align: bool = True) -> np.ndarray:
        """Least-squares coefficients ``(..., k)`` of poses ``(..., J, 3)`` (orthogonal projection);
        ``align`` first puts them into the canonical frame (:func:`canonical_poses`)."""
        P = np.asarray(poses, dtype=np.float64)
        P = canonical_poses(P, self.skeleton) if align else P - P[..., self.skeleton.root:self.skeleton.root + 1, :]
        return np.einsum("...jd,ljd->...l", P - self.mean, self.components)

    def truncated(self, k: int) -> "PoseBasis":
        """The same basis with only its first ``k`` components."""
        if not 1 <= k <= self.k:
            raise InputError(f"truncated: k must be in 1..{self.k}, got {k}")
        return PoseBasis(self.mean, self.components[:k], self.explained_variance[:k], self.skeleton,
                         self.sources, self.total_variance, self.prior)

    def with_prior(self, prior: float) -> "PoseBasis":
        """The same basis with coefficient prior weight ``prior`` (m^2; 0 = none)."""
        return PoseBasis(self.mean, self.components, self.explained_variance, self.skeleton, self.sources,
                         self.total_variance, prior)

    def __repr__(self) -> str:
        extra = f", prior={self.prior:g}" if self.prior else ""
        return f"PoseBasis(skeleton={self.skeleton.name!r}, k={self.k}, sources={len(self.sources)}{extra})"


def hip_pair(skeleton: Skeleton, poses: np.ndarray | None = None) -> tuple[int, int]:
    """``(left, right)`` joints that define the heading (:meth:`Skeleton.heading_pair`: the hips,
    else the shoulders, else any left/right pair); InputError for a skeleton without pairs."""
    pair = skeleton.heading_pair(poses)
    if pair is not None:
        return pair
    raise InputError(f"skeleton {skeleton.name!r} has no left/right joint pairs, so poses cannot be turned to a "
                     f"canonical heading; use align=False (the poses must then share one heading)")


def canonical_poses(poses: np.ndarray, skeleton: Skeleton) -> np.ndarray:
    """Root-relative poses ``(..., J, 3)`` turned about Y so the hip line (right -> left) is +X.

    Input must be Y up (CMU/BVH frame).  Same rule as ``tools/make_mean_poses.py``.
    """
    P = np.asarray(poses, dtype=np.float64)
    r0 = skeleton.root
    P = P - P[..., r0:r0 + 1, :]
    l, r = hip_pair(skeleton, P)
    hip = P[..., l, :] - P[..., r, :]
    ang = np.arctan2(-hip[..., 2], hip[..., 0])
    return P @ np.swapaxes(rotation_y(-ang), -1, -2)


def fit_basis(sequences: Sequence[np.ndarray] | np.ndarray, skeleton: Skeleton, k: int, *, align: bool = True,
              sources: Sequence[str] = (), prior: float = 0.0, groups: Sequence[str] | None = None,
              mirror: bool = False) -> PoseBasis:
    """PCA pose basis of training poses (Sec. 4.1.6.1).

    Args:
        sequences: one ``(T, J, 3)`` array or a list of them, metres, **Y up**.
        skeleton: their joint set.
        k: number of base poses (the thesis finds 4-10 best, 6 on its test sequences: Fig. 4.8).
        align: make every pose root-relative and turn it to the canonical heading first
            (:func:`canonical_poses`); ``False`` only subtracts the root.
        sources: labels stored with the basis.
        prior: coefficient prior weight stored with the basis (m^2; 0 = the thesis; the shipped
            ``walk-wide`` basis: k = 30 with :data:`WIDE_PRIOR`).
        groups: one label per sequence (e.g. the person); every group then weighs the same in the
            mean and the covariance, however many poses it has (each pose ``1 / (groups x its group's
            poses)``).  None = every pose the same (the thesis), which lets the person with the longest
            recordings shape the basis.
        mirror: also use every pose's left-right mirror image (X negated, the skeleton's left and right
            joints swapped), so that the basis holds each asymmetry of gait on both sides.  The shipped
            ``walk-wide`` basis uses both (:func:`fit_wide_basis`).
    Returns:
        a :class:`PoseBasis` with ``min(k, n_poses - 1, 3J)`` components; with ``prior`` > 0 also
        at most as many as have non-zero variance.

    Example:
        >>> from monocap.data import demo_walk
        >>> P, sk = demo_walk()
        >>> b = fit_basis([P], sk, k=6)
        >>> b.components.shape, bool(b.explained_variance.sum() / b.total_variance > 0.9)
        ((6, 17, 3), True)
    """
    seqs = [sequences] if isinstance(sequences, np.ndarray) and np.ndim(sequences) == 3 else list(sequences)
    J = skeleton.num_joints
    if not seqs:
        raise InputError("fit_basis: no training sequences given")
    arrs = []
    for i, s in enumerate(seqs):
        a = np.asarray(s, dtype=np.float64)
        label = sources[i] if i < len(sources) else f"sequence {i}"
        if a.ndim != 3 or a.shape[1:] != (J, 3):
            raise InputError(f"fit_basis: {label}: expected poses (T, {J}, 3) for skeleton {skeleton.name!r}, "
                             f"got {a.shape}")
        if not np.isfinite(a).all():
            raise InputError(f"fit_basis: {label}: poses contain NaN or infinite values")
        arrs.append(a)
    P = np.concatenate(arrs)
    if isinstance(k, bool) or int(k) != k or k < 1:
        raise InputError(f"fit_basis: k must be a positive integer, got {k!r}")
    if P.shape[0] < 2:
        raise InputError("fit_basis: need at least 2 training poses")
    r0 = skeleton.root
    P = canonical_poses(P, skeleton) if align else P - P[:, r0:r0 + 1]
    if mirror:
        P = np.concatenate([P, mirror_poses(P, skeleton)])
    if groups is None:
        mean = P.mean(0)
        D = (P - mean).reshape(len(P), -1)
        # eigen-decomposition of the small 3J x 3J covariance (fast for many poses)
        cov = D.T @ D / (len(P) - 1)
    else:
        w = _pose_weights([len(a) for a in arrs], groups)
        w = np.concatenate([w, w]) if mirror else w
        w = w / w.sum()
        mean = (w @ P.reshape(len(P), -1)).reshape(J, 3)
        D = (P - mean).reshape(len(P), -1)
        # the weighted sample covariance (Bessel's correction for reliability weights: n / (n - 1) when equal)
        cov = (D * w[:, None]).T @ D / max(1.0 - float(w @ w), 1e-12)
    ev, V = np.linalg.eigh(cov)
    order = np.argsort(ev)[::-1]
    ev, V = np.maximum(ev[order], 0.0), V[:, order]
    kk = int(min(k, len(P) - 1, D.shape[1]))
    if prior > 0:
        kk = min(kk, int((ev > 1e-12 * max(ev[0], 1e-300)).sum()))
    comps = V[:, :kk].T
    # deterministic sign: the largest-magnitude entry of each component is positive
    sgn = np.sign(comps[np.arange(kk), np.abs(comps).argmax(1)])
    comps = comps * sgn[:, None]
    return PoseBasis(mean, comps.reshape(kk, J, 3), ev[:kk], skeleton, tuple(sources), float(ev.sum()), prior)


def fit_wide_basis(sequences: Sequence[np.ndarray], skeleton: Skeleton, groups: Sequence[str],
                   sources: Sequence[str] = ()) -> PoseBasis:
    """The ``walk-wide`` form of :func:`fit_basis`, made for people the basis never saw: :data:`WIDE_K`
    base poses, the coefficient prior :data:`WIDE_PRIOR`, every person (``groups``, one label per
    sequence) weighing the same and every pose also mirrored left-right (docs/bench_unseen.md)."""
    return fit_basis(sequences, skeleton, WIDE_K, sources=sources, prior=WIDE_PRIOR, groups=groups, mirror=True)


def mirror_poses(poses: np.ndarray, skeleton: Skeleton) -> np.ndarray:
    """Left-right mirror images ``(..., J, 3)`` of poses: X negated and the skeleton's left and right
    joints swapped (a canonical pose, hip line on +X, stays canonical); InputError for a skeleton
    without left/right pairs."""
    if not skeleton.left:
        raise InputError(f"skeleton {skeleton.name!r} has no left/right joint pairs to mirror; fit without mirror")
    Q = np.array(poses, dtype=np.float64)[..., skeleton.flip_indices(), :]
    Q[..., 0] *= -1.0
    return Q


def _pose_weights(lengths: Sequence[int], groups: Sequence[str]) -> np.ndarray:
    """Per-pose weights (unnormalised) of :func:`fit_basis` with ``groups``: ``1 / n_group`` each."""
    groups = [str(g) for g in groups]
    if len(groups) != len(lengths):
        raise InputError(f"fit_basis: groups has {len(groups)} labels for {len(lengths)} sequences; give one per sequence")
    n: dict[str, int] = {}
    for g, t in zip(groups, lengths):
        n[g] = n.get(g, 0) + int(t)
    return np.concatenate([np.full(int(t), 1.0 / n[g]) for g, t in zip(groups, lengths)])


def check_basis_skeleton(basis: PoseBasis, skeleton: Skeleton, what: str = "input") -> None:
    """InputError unless ``basis`` was built for the joints and tree of ``skeleton``."""
    b = basis.skeleton
    if b.joints != skeleton.joints or b.parents != skeleton.parents:
        raise InputError(f"pose basis is for skeleton {b.name!r} ({b.num_joints} joints) but the {what} uses "
                         f"{skeleton.name!r} ({skeleton.num_joints} joints); convert the keypoints "
                         f"(`monocap skeletons --map FROM TO`) or fit a basis for {skeleton.name!r} "
                         f"(`monocap basis fit ... --skeleton {skeleton.name}`)")


# ---------------------------------------------------------------------------------- files
def save_basis(basis: PoseBasis, path: str | os.PathLike) -> Path:
    """Write ``basis`` to ``path`` (``.npz``, compressed, atomically; no ``.npz`` is appended)."""
    from ...io.npz import _skeleton_string
    sk_text, _ = _skeleton_string(basis.skeleton, f"save_basis({str(path)!r})")
    arrays = {"mean": basis.mean, "components": basis.components, "explained_variance": basis.explained_variance,
              "total_variance": np.asarray(basis.total_variance), "skeleton": np.asarray(sk_text),
              "sources": np.asarray(list(basis.sources), dtype=str) if basis.sources else np.zeros(0, dtype="<U1"),
              "prior": np.asarray(basis.prior)}
    # (numpy's stub: a key of **arrays could be savez_compressed's own allow_pickle flag)
    return atomic_write(path, lambda fh: np.savez_compressed(fh, **arrays))  # type: ignore[arg-type]


def _shipped_path(name: str):
    return resources.files("monocap.data").joinpath(f"basis_{name.replace('-', '_')}.npz")


def load_basis(path_or_name: str | os.PathLike | PoseBasis) -> PoseBasis:
    """A basis from an ``.npz`` written by :func:`save_basis`, or a shipped one by name
    (``'walk'``, ``'run'``, ``'jump'``).  A :class:`PoseBasis` is returned as it is.

    Raises:
        InputError: naming the file, if it is missing, unreadable or not a pose basis.
    """
    if isinstance(path_or_name, PoseBasis):
        return path_or_name
    from ...io.npz import _read_arrays, _resolve
    name = str(path_or_name)
    if name in SHIPPED_BASES and not Path(name).exists():
        with resources.as_file(_shipped_path(name)) as p:
            if not Path(p).exists():
                raise InputError(f"shipped basis {name!r} is missing from the package (run tools/make_bases.py)")
            return _load(Path(p), f"shipped basis {name!r}", _read_arrays, _resolve)
    p = Path(path_or_name)
    if not p.exists() and not p.suffix:
        raise InputError(f"basis {name!r}: no such file, and not a shipped basis ({', '.join(SHIPPED_BASES)})")
    return _load(p, str(p), _read_arrays, _resolve)


def _load(p: Path, where: str, _read_arrays, _resolve) -> PoseBasis:
    raw = _read_arrays(p)
    missing = [k for k in ("mean", "components", "explained_variance", "skeleton") if k not in raw]
    if missing:
        raise InputError(f"{where}: not a pose basis (missing {', '.join(missing)}); write one with "
                         f"`monocap basis fit` or monocap.methods.pca.basis.save_basis")
    sk_arr = raw["skeleton"]
    if sk_arr.shape != () or sk_arr.dtype.kind not in "US":
        raise InputError(f"{where}: 'skeleton' must be a single string")
    skeleton = _resolve(str(sk_arr.item()), where)
    sources = tuple(str(s) for s in np.asarray(raw.get("sources", np.zeros(0, "<U1"))).reshape(-1))
    tv = raw.get("total_variance")
    pr = raw.get("prior")
    try:
        return PoseBasis(raw["mean"], raw["components"], raw["explained_variance"], skeleton, sources,
                         float(np.asarray(tv).reshape(())) if tv is not None else float("nan"),
                         float(np.asarray(pr).reshape(())) if pr is not None else 0.0)
    except InputError as e:
        raise InputError(f"{where}: {e.args[0]}") from None
    except (TypeError, ValueError) as e:
        raise InputError(f"{where}: bad pose basis ({e})".splitlines()[0]) from None
