"""Human3.6M in the VideoPose3D ``.npz`` format, and the 3d-pose-baseline ``cameras.h5``.

Layouts (../shared/data/h36m/README.md; Pavllo et al., CVPR 2019, ``common/h36m_dataset.py``):

* ``data_3d_h36m.npz``: ``positions_3d`` = ``{subject: {action: (T, 32, 3)}}``, metres, Human3.6M
  world frame (**Z up**), not root-relative.
* ``data_2d_h36m_sh_pt_mpii.npz``: ``positions_2d`` = ``{subject: {action: [4 x (T, 16, 2)]}}``
  Stacked-Hourglass detections in pixels, raw MPII joint order (:data:`SH16_TO_H36M32`), one
  array per camera in the order of :data:`H36M_CAMERA_IDS`; ``metadata`` = a small dict.
* ``cameras.h5``: ``subject{n}/camera{k}/{R,T,f,c,k,p,Name}``; ``R`` stored column-major (MATLAB)
  and transposed here; ``X_cam = R (X_world - T)`` in millimetres.

**Pickle.**  VideoPose3D stores each dict as a 0-d object array, which numpy can only write with
pickle.  These two loaders are the one place in monocap that reads pickled data, and they do it
with a restricted unpickler that accepts nothing but dicts, lists, strings, numbers and numpy
arrays/dtypes (no other class can be built, so a crafted file cannot run code); every other
reader uses ``allow_pickle=False``.  Only the layouts above are accepted.

Human3.6M is research-only: never copy these files, or anything derived from them, into the
repository or a package.
"""
from __future__ import annotations

import os
import pickle
import re
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Mapping

import numpy as np

from ..camera import perspective_project, world_to_camera
from ..errors import InputError

__all__ = [
    "H36MCamera",
    "load_h36m_3d",
    "load_h36m_2d",
    "load_h36m_cameras",
    "h36m_sequences",
    "base_action",
    "H36M_ACTIONS",
    "H36M_CAMERA_IDS",
    "H36M_TRAIN_SUBJECTS",
    "H36M_TEST_SUBJECTS",
    "SH16_TO_H36M32",
]

#: The 15 Human3.6M actions, as named in the VideoPose3D files (Tables 5.1/5.2 columns).
H36M_ACTIONS = ("Directions", "Discussion", "Eating", "Greeting", "Phoning", "Photo", "Posing",
                "Purchases", "Sitting", "SittingDown", "Smoking", "Waiting", "WalkDog", "Walking",
                "WalkTogether")
#: Camera ids in list order (camera k of cameras.h5 = index k-1 = the 2D file's list index).
H36M_CAMERA_IDS = ("54138969", "55011271", "58860488", "60457274")
H36M_TRAIN_SUBJECTS = ("S1", "S5", "S6", "S7", "S8")
H36M_TEST_SUBJECTS = ("S9", "S11")
#: h36m32 index of each Stacked-Hourglass (MPII-order) joint, 3d-pose-baseline's correspondence.
#: SH 7 (MPII thorax) vs H36M 12 (spine) and SH 9 (head top) vs H36M 15 (head end) are not the
#: same points (about 45 px and 20 px apart in the image).
SH16_TO_H36M32 = (3, 2, 1, 6, 7, 8, 0, 12, 13, 15, 27, 26, 25, 17, 18, 19)

_H36M_ALIASES = {a.lower(): a for a in H36M_ACTIONS}
_H36M_ALIASES.update({"takingphoto": "Photo", "walkingdog": "WalkDog", "walkingtogether": "WalkTogether"})


# ====================================================================== action names
def _split_take(name: str) -> tuple[str, str | None]:
    """``'Walking 1'`` -> ``('Walking', '1')``; underscores count as spaces (``'Walking_1'``)."""
    s = name.strip().replace("_", " ")
    m = re.fullmatch(r"(.*?)\s*(\d+)", s)
    if m and m.group(1):
        return m.group(1).strip(), m.group(2)
    return s, None


def base_action(name: str) -> str:
    """The Human3.6M action of a sequence name, without its take number.

    Aliases are unified (``'TakingPhoto'`` -> ``'Photo'``, ``'WalkingDog'`` -> ``'WalkDog'``);
    ``'WalkDog'`` and ``'WalkTogether'`` stay distinct from ``'Walking'``.  A name that is no
    Human3.6M action is returned without its take number, otherwise unchanged.

    Example:
        >>> base_action("Walking 1"), base_action("WalkDog 1"), base_action("TakingPhoto")
        ('Walking', 'WalkDog', 'Photo')
    """
    stem, _ = _split_take(name)
    return _H36M_ALIASES.get(stem.replace(" ", "").lower(), stem)


def h36m_sequences(data_3d: Mapping[str, Mapping[str, np.ndarray]], subjects: str | Iterable[str],
                   actions: str | Iterable[str] | None = None) -> list[tuple[str, str, np.ndarray]]:
    """Select sequences of ``{subject: {action: poses}}`` (as from :func:`load_h36m_3d`).

    Args:
        data_3d: the nested dict.
        subjects: ``'S9'`` or e.g. :data:`H36M_TEST_SUBJECTS`.
        actions: None for all; otherwise action names.  A name without a take number (``'Walking'``,
            ``'TakingPhoto'``) selects every take of that action (``'Walking'``, ``'Walking 1'``,
            ... but not ``'WalkDog'``); a name with one (``'Walking 1'``) selects that sequence only.
    Returns:
        ``[(subject, action, poses), ...]`` in the order of ``subjects``, then sorted by action name.
    Raises:
        KeyError: an unknown subject.  ValueError: an action name that is no Human3.6M action.
    """
    subjects = [subjects] if isinstance(subjects, str) else list(subjects)
    wanted_base: set[str] = set()
    wanted_exact: set[str] = set()
    if actions is not None:
        for a in [actions] if isinstance(actions, str) else actions:
            base = base_action(a)
            if base not in H36M_ACTIONS:
                raise ValueError(f"unknown Human3.6M action {a!r}; actions: {', '.join(H36M_ACTIONS)}")
            stem, take = _split_take(a)
            if take is None:
                wanted_base.add(base)
            else:
                wanted_exact.add(f"{base} {take}")
    out = []
    for s in subjects:
        if s not in data_3d:
            raise KeyError(f"subject {s!r} not in the data; subjects: {', '.join(data_3d)}")
        for name in sorted(data_3d[s]):
            if actions is not None:
                _, take = _split_take(name)
                exact = base_action(name) + ("" if take is None else f" {take}")
                if base_action(name) not in wanted_base and exact not in wanted_exact:
                    continue
            out.append((s, name, data_3d[s][name]))
    return out


# ====================================================================== restricted pickle
class _ArrayUnpickler(pickle.Unpickler):
    """Builds only builtin containers/scalars and numpy arrays (what VideoPose3D files hold)."""

    _ALLOWED = {
        ("numpy", "ndarray"), ("numpy", "dtype"),
        ("numpy._core.multiarray", "_reconstruct"), ("numpy.core.multiarray", "_reconstruct"),
        ("numpy._core.multiarray", "scalar"), ("numpy.core.multiarray", "scalar"),
        ("numpy._core.numeric", "_frombuffer"), ("numpy.core.numeric", "_frombuffer"),
    }

    def find_class(self, module: str, name: str) -> Any:
        if (module, name) not in self._ALLOWED:
            raise pickle.UnpicklingError(f"refusing to build {module}.{name}")
        if module.startswith("numpy.core.") and hasattr(np, "_core"):
            module = "numpy._core." + module[len("numpy.core."):]   # files written by numpy < 2
        return super().find_class(module, name)


def _read_pickled_npz(path: str | os.PathLike, keys: tuple[str, ...], what: str) -> dict[str, Any]:
    """The 0-d object arrays ``keys`` of a VideoPose3D ``.npz``, unwrapped to Python objects."""
    p = Path(path)
    where = str(p)
    try:
        zf = zipfile.ZipFile(p)
    except FileNotFoundError:
        raise InputError(f"{where}: file not found") from None
    except (OSError, zipfile.BadZipFile) as e:
        raise InputError(f"{where}: not a readable .npz archive ({type(e).__name__}); expected {what}") from None
    out: dict[str, Any] = {}
    with zf:
        names = set(zf.namelist())
        for key in keys:
            if key + ".npy" not in names:
                found = ", ".join(sorted(n.removesuffix(".npy") for n in names))
                raise InputError(f"{where}: no {key!r} array (found: {found}); expected {what}")
            try:
                with zf.open(key + ".npy") as fh:
                    version = np.lib.format.read_magic(fh)
                    header = (np.lib.format.read_array_header_1_0 if version == (1, 0)
                              else np.lib.format.read_array_header_2_0)
                    shape, _, dtype = header(fh)
                    if shape != () or not dtype.hasobject:
                        raise InputError(f"{where}: {key!r} is a {dtype} array of shape {shape}, not the "
                                         f"dict that {what} stores")
                    arr = _ArrayUnpickler(fh, encoding="latin1").load()
            except InputError:
                raise
            except pickle.UnpicklingError as e:
                raise InputError(f"{where}: {key!r} holds objects other than dicts/lists/arrays ({e}); "
                                 f"not loaded") from None
            except Exception as e:  # damaged member: zlib/EOF/format errors
                raise InputError(f"{where}: {key!r} is damaged ({type(e).__name__}: {e})".splitlines()[0]) from None
            value = arr.item() if isinstance(arr, np.ndarray) and arr.shape == () else arr
            out[key] = value
    return out


def _nested(obj: Any, where: str, key: str) -> dict:
    if not isinstance(obj, dict) or not all(isinstance(v, dict) for v in obj.values()):
        raise InputError(f"{where}: {key!r} must be a dict {{subject: {{action: ...}}}}, got {type(obj).__name__}")
    return obj


# ====================================================================== loaders
def load_h36m_3d(path: str | os.PathLike) -> dict[str, dict[str, np.ndarray]]:
    """3D ground truth from VideoPose3D's ``data_3d_h36m.npz``.

    Returns:
        ``{subject: {action: (T, 32, 3)}}`` float64, metres, Human3.6M world frame (Z up), joints
        in the ``h36m32`` order (:func:`monocap.skeleton.get_skeleton`).
    Raises:
        InputError: naming the file, for any other layout.
    """
    where = str(path)
    d = _nested(_read_pickled_npz(path, ("positions_3d",), "VideoPose3D 3D positions")["positions_3d"],
                where, "positions_3d")
    out: dict[str, dict[str, np.ndarray]] = {}
    for s, acts in d.items():
        out[s] = {}
        for a, arr in acts.items():
            if not isinstance(arr, np.ndarray) or arr.ndim != 3 or arr.shape[1:] != (32, 3):
                shape = getattr(arr, "shape", type(arr).__name__)
                raise InputError(f"{where}: positions_3d[{s!r}][{a!r}] must be (T, 32, 3), got {shape}")
            out[s][a] = arr.astype(np.float64)
    return out


def load_h36m_2d(path: str | os.PathLike) -> tuple[dict[str, dict[str, list[np.ndarray]]], dict]:
    """2D detections from a VideoPose3D ``data_2d_h36m_*.npz`` (e.g. ``..._sh_pt_mpii.npz``).

    Returns:
        ``(positions, metadata)``: ``positions[subject][action]`` is a list of 4 float64 arrays
        ``(T, J, 2)`` in pixels, one per camera in :data:`H36M_CAMERA_IDS` order (J = 16 MPII
        joints for the SH file, see :data:`SH16_TO_H36M32`); ``metadata`` is the file's dict
        (``num_joints``, ``keypoints_symmetry``).
    Raises:
        InputError: naming the file, for any other layout.
    """
    where = str(path)
    raw = _read_pickled_npz(path, ("positions_2d", "metadata"), "VideoPose3D 2D positions")
    d = _nested(raw["positions_2d"], where, "positions_2d")
    meta = raw["metadata"]
    if not isinstance(meta, dict):
        raise InputError(f"{where}: 'metadata' must be a dict, got {type(meta).__name__}")
    J = meta.get("num_joints")
    out: dict[str, dict[str, list[np.ndarray]]] = {}
    for s, acts in d.items():
        out[s] = {}
        for a, views in acts.items():
            if not isinstance(views, (list, tuple)) or len(views) != len(H36M_CAMERA_IDS):
                raise InputError(f"{where}: positions_2d[{s!r}][{a!r}] must be a list of "
                                 f"{len(H36M_CAMERA_IDS)} arrays (one per camera)")
            arrs = []
            for c, v in enumerate(views):
                if not isinstance(v, np.ndarray) or v.ndim != 3 or v.shape[-1] != 2 or \
                        (J is not None and v.shape[1] != J):
                    shape = getattr(v, "shape", type(v).__name__)
                    raise InputError(f"{where}: positions_2d[{s!r}][{a!r}][{c}] must be (T, {J or 'J'}, 2), got {shape}")
                arrs.append(v.astype(np.float64))
            out[s][a] = arrs
    return out, meta


@dataclass(frozen=True, eq=False)
class H36MCamera:
    """One calibrated Human3.6M camera (3d-pose-baseline's ``cameras.h5``).

    Attributes:
        R: ``(3, 3)`` world -> camera rotation (already transposed from the file).
        T: ``(3,)`` camera centre in world coordinates, **millimetres** (``X_cam = R (X - T)``).
        f, c: ``(2,)`` focal lengths and principal point, pixels.
        k: ``(3,)`` radial and p: ``(2,)`` tangential distortion.
        id: camera id, e.g. ``'54138969'``.
    """

    R: np.ndarray
    T: np.ndarray
    f: np.ndarray
    c: np.ndarray
    k: np.ndarray
    p: np.ndarray
    id: str

    def to_camera(self, points_world_m: np.ndarray) -> np.ndarray:
        """World points ``(..., 3)`` metres -> camera coordinates ``(..., 3)`` metres (Z forward)."""
        X = np.asarray(points_world_m, dtype=np.float64)
        return world_to_camera(X * 1000.0, self.R, self.T) / 1000.0

    def project(self, points_world_m: np.ndarray, *, distort: bool = True) -> np.ndarray:
        """World points ``(..., J, 3)`` metres -> pixels ``(..., J, 2)`` (full perspective).

        With ``distort`` (default) applies the radial/tangential model of 3d-pose-baseline's
        ``project_point_radial``, which is what the README's 9.23 px alignment check uses.
        """
        Xc = world_to_camera(np.asarray(points_world_m, dtype=np.float64) * 1000.0, self.R, self.T)
        if distort:
            return perspective_project(Xc, self.f, self.c, self.k, self.p)
        return perspective_project(Xc, self.f, self.c)


def load_h36m_cameras(path: str | os.PathLike) -> dict[str, dict[int, H36MCamera]]:
    """Cameras from 3d-pose-baseline's ``cameras.h5``.

    Returns:
        ``{'S9': {0: H36MCamera, ..., 3: H36MCamera}, ...}``; index k-1 is the file's ``camera{k}``
        and the list index in the 2D file (ids :data:`H36M_CAMERA_IDS`).
    Raises:
        InputError: naming the file, if it is not an HDF5 file of this layout.
    """
    import h5py  # a core dependency, imported here to keep `import monocap.io.videopose3d` light

    where = str(path)
    if not Path(path).is_file():
        raise InputError(f"{where}: file not found")
    try:
        h5 = h5py.File(path, "r")
    except OSError as e:
        raise InputError(f"{where}: not a readable HDF5 file ({e})".splitlines()[0]) from None
    out: dict[str, dict[int, H36MCamera]] = {}
    with h5:
        groups = sorted((g for g in h5 if re.fullmatch(r"subject\d+", g)), key=lambda g: int(g[7:]))
        if not groups:
            raise InputError(f"{where}: no 'subject<n>' groups; expected 3d-pose-baseline's cameras.h5")
        shapes = {"R": (3, 3), "T": (3,), "f": (2,), "c": (2,), "k": (3,), "p": (2,)}
        for g in groups:
            subject = "S" + g[7:]
            out[subject] = {}
            for k in range(1, len(H36M_CAMERA_IDS) + 1):
                key = f"{g}/camera{k}"
                if key not in h5:
                    raise InputError(f"{where}: missing group {key!r}")
                grp = h5[key]
                vals = {}
                for name, shape in shapes.items():
                    if name not in grp:
                        raise InputError(f"{where}: missing dataset {key}/{name}")
                    v = np.asarray(grp[name][()], dtype=np.float64)
                    if v.size != int(np.prod(shape)):
                        raise InputError(f"{where}: {key}/{name} has shape {v.shape}, expected {shape}")
                    vals[name] = v.reshape(shape)
                # Stored from MATLAB (column-major): the file holds R^T (README, 3d-pose-baseline cameras.py).
                vals["R"] = vals["R"].T.copy()
                cam_id = "".join(chr(int(c)) for c in np.asarray(grp["Name"][()]).ravel()) if "Name" in grp else ""
                if cam_id and cam_id != H36M_CAMERA_IDS[k - 1]:
                    raise InputError(f"{where}: {key} is camera {cam_id!r}, expected {H36M_CAMERA_IDS[k - 1]!r}")
                for v in vals.values():
                    v.setflags(write=False)
                out[subject][k - 1] = H36MCamera(id=cam_id or H36M_CAMERA_IDS[k - 1], **vals)
    return out
