"""Static plots (optional extra ``plot``: ``pip install 'monocap[plot]'``, matplotlib).

Every function writes a PNG atomically and returns its path; matplotlib is imported only here
and only when a plot is made, with the non-interactive Agg backend.
"""
from __future__ import annotations

from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from .io.atomic import atomic_write

__all__ = ["plot_series", "plot_convergence"]


def _pyplot():
    try:
        import matplotlib
    except ImportError:
        raise ImportError("plots need matplotlib: pip install 'monocap[plot]'") from None
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def plot_series(path: str | Path, series: Mapping[str, tuple[Sequence[float], Sequence[float]]], *,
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
