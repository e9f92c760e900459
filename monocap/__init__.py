"""monocap: markerless 3D human motion capture from one uncalibrated camera (Wandt 2020).

The top-level names, ``__version__`` included, are loaded on first use (PEP 562 module
``__getattr__``), so ``import monocap`` stays cheap (a few ms): numpy is imported only when one of
them is touched, scipy and h5py only by the functions that need them.

Example:
    >>> import monocap
    >>> monocap.get_skeleton("h36m17").num_joints
    17
"""
from __future__ import annotations

from importlib import import_module
from typing import TYPE_CHECKING, Any

#: public name -> module that defines it
_EXPORTS = {
    "Skeleton": "monocap.skeleton",
    "get_skeleton": "monocap.skeleton",
    "Observations": "monocap.observations",
    "reconstruct": "monocap.registry",
    "load_observations": "monocap.io.npz",
    "reconstruct_kcs": "monocap.methods.kcs",
    "load_monocap_npz": "monocap.io.npz",
    "save_monocap_npz": "monocap.io.npz",
}

__all__ = ["__version__", *_EXPORTS]

if TYPE_CHECKING:  # static type checkers and IDEs see the real objects
    __version__: str
    from monocap.io.npz import load_monocap_npz, load_observations, save_monocap_npz
    from monocap.observations import Observations
    from monocap.registry import reconstruct
    from monocap.methods.kcs import reconstruct_kcs
    from monocap.skeleton import Skeleton, get_skeleton


def _package_version() -> str:
    """The installed distribution's version; "0.0.0" for a source tree that was never installed."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("monocap")
    except PackageNotFoundError:
        return "0.0.0"


def __getattr__(name: str) -> Any:
    if name == "__version__":
        value = globals()["__version__"] = _package_version()
        return value
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'monocap' has no attribute {name!r}")
    value = getattr(import_module(module), name)
    globals()[name] = value  # later look-ups bypass __getattr__
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
