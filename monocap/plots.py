"""Static plots (optional extra ``plot``: ``pip install 'monocap[plot]'``, matplotlib).

Every function writes a PNG atomically and returns its path; matplotlib is imported only here
and only when a plot is made, with the non-interactive Agg backend.
"""
from __future__ import annotations

from pathlib import Path
from typing import Mapping, Sequence

import numpy as np
from numpy.typing import ArrayLike

from .io.atomic import atomic_write

__all__ = ["plot_series", "plot_convergence", "plot_skeleton_grid", "plot_bone_lengths", "plot_joint_errors"]


def _pyplot():
    try:
        import matplotlib
    except ImportError:
        raise ImportError("plots need matplotlib: pip install 'monocap[plot]'") from None
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def plot_series(path: str | Path, series: Mapping[str, tuple[ArrayLike, ArrayLike]], *,
                title: str, xlabel: str, ylabel: str, logx: bool = False) -> Path:
    """Line plot of ``{label: (x, y)}`` to ``path`` (PNG)."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6, 4), dpi=120)
    for label, (x, y) in series.items():
        ax.plot(np.asarray(x, float), np.asarray(y, float), marker="o", label=label)
    if logx:
        ax.set_xscale("symlog", linthresh=0.1)
    ax.set(title=title, xlabel=xlabel, ylabel=ylabel)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    out = atomic_write(path, lambda fh: fig.savefig(fh, format="png"))
    plt.close(fig)
    return out


def plot_convergence(path: str | Path, reprojection_px: Sequence[float], *, title: str = "convergence") -> Path:
    """Reprojection error per step (thesis Figs. 4.12 / 4.29: steps alternate between the shape
    or coefficient step and the camera step) to ``path`` (PNG)."""
    r = np.asarray(reprojection_px, dtype=float)
    if r.ndim != 1 or r.size == 0:
        raise ValueError("plot_convergence: need a non-empty 1-D sequence of reprojection errors")
    return plot_series(path, {"reprojection error": (np.arange(r.size), r)}, title=title, xlabel="step",
                       ylabel="RMS reprojection error (px)")


def _save(fig, plt, path) -> Path:
    fig.tight_layout()
    out = atomic_write(path, lambda fh: fig.savefig(fh, format="png"))
    plt.close(fig)
    return out


def plot_skeleton_grid(path: str | Path, poses, skeleton, *, count: int = 8, title: str = "",
                       y_up: bool = True) -> Path:
    """``count`` evenly spaced frames of ``poses (T, J, 3)`` as 3D skeletons in a grid (left side
    blue, right red), one shared scale, to ``path`` (PNG)."""
    P = np.asarray(poses, dtype=float)
    if P.ndim != 3 or P.shape[1:] != (skeleton.num_joints, 3):
        raise ValueError(f"plot_skeleton_grid: poses must be (T, {skeleton.num_joints}, 3), got {P.shape}")
    plt = _pyplot()
    idx = np.unique(np.linspace(0, len(P) - 1, max(1, min(count, len(P)))).round().astype(int))
    cols = min(4, len(idx))
    rows = int(np.ceil(len(idx) / cols))
    fig = plt.figure(figsize=(3 * cols, 3.2 * rows), dpi=110)
    Q = P - P[:, skeleton.root:skeleton.root + 1]
    r = float(np.nanmax(np.abs(Q))) or 1.0
    for k, t in enumerate(idx):
        ax = fig.add_subplot(rows, cols, k + 1, projection="3d")
        X = Q[t] if y_up else Q[t] * np.array([1, -1, -1])
        for j, p in enumerate(skeleton.parents):
            if p >= 0:
                c = "tab:blue" if j in skeleton.left else ("tab:red" if j in skeleton.right else "0.3")
                # matplotlib's 3D axes are z up: plot (x, z, y)
                ax.plot([X[p, 0], X[j, 0]], [X[p, 2], X[j, 2]], [X[p, 1], X[j, 1]], color=c, lw=2)
        ax.set(xlim=(-r, r), ylim=(-r, r), zlim=(-r, r), title=f"frame {t}")
        ax.set_xticklabels([])
        ax.set_yticklabels([])
        ax.set_zticklabels([])
        ax.view_init(elev=10, azim=-60)
    if title:
        fig.suptitle(title)
    return _save(fig, plt, path)


def plot_bone_lengths(path: str | Path, poses, skeleton, *, fps: float | None = None, title: str = "") -> Path:
    """Every bone's length over time (mm) to ``path`` (PNG): a lifted sequence's bones should be flat."""
    from .skeleton import bone_lengths
    P = np.asarray(poses, dtype=float)
    L = bone_lengths(P, skeleton) * 1000.0
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(8, 4.5), dpi=110)
    t = np.arange(len(P)) / fps if fps else np.arange(len(P))
    names = [skeleton.joints[j] for j, p in enumerate(skeleton.parents) if p >= 0]
    for b in range(L.shape[1]):
        ax.plot(t, L[:, b], lw=1, marker="o" if len(P) < 3 else None, label=f"{names[b]} ({np.nanstd(L[:, b]):.1f})")
    ax.set(title=title or "bone lengths", xlabel="s" if fps else "frame", ylabel="length (mm)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=6, ncol=2, title="bone (std, mm)", title_fontsize=7, loc="upper right")
    return _save(fig, plt, path)


def plot_joint_errors(path: str | Path, poses, ground_truth, skeleton, *, title: str = "") -> Path:
    """Per-joint PA-MPJPE (mean over frames, mm) as bars to ``path`` (PNG)."""
    from .metrics import _pa_dists
    P, G = np.asarray(poses, float), np.asarray(ground_truth, float)
    if P.shape != G.shape:
        raise ValueError(f"plot_joint_errors: prediction {P.shape} and ground truth {G.shape} differ")
    e = _pa_dists(P, G).mean(0)
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(8, 4), dpi=110)
    ax.bar(np.arange(len(e)), e, color=["tab:blue" if j in skeleton.left else "tab:red" if j in skeleton.right
                                        else "0.5" for j in range(len(e))])
    ax.set_xticks(np.arange(len(e)), skeleton.joints, rotation=60, fontsize=7)
    ax.set(title=title or "per-joint error", ylabel=f"PA-MPJPE (mm), mean {e.mean():.1f}")
    ax.grid(True, axis="y", alpha=0.3)
    return _save(fig, plt, path)
