"""monocap's own keypoint/pose file: a plain ``.npz`` archive, readable without pickle.

Keys (all arrays; names are the contract, see also STYLE.md "Conventions"):

=================  =============  ==========================================================
``keypoints_2d``   ``(T, J, 2)``  image coordinates in pixels (x right, y down); optional
``confidence``     ``(T, J)``     in [0, 1], 0 = missing joint; optional, needs keypoints_2d
``poses_3d``       ``(T, J, 3)``  3D joint positions in metres; optional
``skeleton``       ``()`` str     a built-in skeleton name (``"h36m17"``) or the JSON of a
                                  custom :class:`~monocap.skeleton.Skeleton` (``to_json()``)
``fps``            ``()`` float   frames per second; optional
=================  =============  ==========================================================

At least one of ``keypoints_2d`` and ``poses_3d`` must be present; when both are, they have the
same T.  J always equals the skeleton's joint count.  Coordinates of ``keypoints_2d`` may be NaN
only where ``confidence`` is 0 (missing joints), which is what
:func:`monocap.methods.base.check_observations` accepts.  Any further arrays (``extra_arrays``)
are stored and returned under their own names.

Files are always read with ``allow_pickle=False``: a monocap file never holds Python objects, so
opening one cannot run code.  Writes go through :func:`monocap.io.atomic.atomic_write`.
"""
from __future__ import annotations

import math
import os
import zipfile
import zlib
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from ..observations import Observations
from ..skeleton import (
    Skeleton,
    builtin_mismatch,
    get_skeleton,
    list_skeletons,
    resolve_skeleton,
)
from .atomic import atomic_write

__all__ = ["save_monocap_npz", "load_monocap_npz", "load_observations", "STANDARD_KEYS"]

#: Keys with a fixed meaning; everything else in a file is an extra array.
STANDARD_KEYS = ("keypoints_2d", "confidence", "poses_3d", "skeleton", "fps")


# ---------------------------------------------------------------------------------- skeleton
def _same_as_builtin(sk: Skeleton) -> bool:
    if sk.name not in list_skeletons():
        return False
    ref = get_skeleton(sk.name)
    if (sk.joints, sk.parents, sk.left, sk.right, tuple(sk.extra_bones)) != \
            (ref.joints, ref.parents, ref.left, ref.right, tuple(ref.extra_bones)):
        return False
    if (sk.rest_pose is None) != (ref.rest_pose is None):
        return False
    return sk.rest_pose is None or (ref.rest_pose is not None and bool(np.allclose(sk.rest_pose, ref.rest_pose, atol=1e-6)))


def _skeleton_string(skeleton: Skeleton | str, where: str) -> tuple[str, Skeleton]:
    """``(text to store, resolved Skeleton)``: a built-in name when it is one, else JSON."""
    if isinstance(skeleton, Skeleton):
        why = builtin_mismatch(skeleton)
        if why:     # it would be stored as JSON that load_monocap_npz refuses
            raise InputError(f"{where}: {why}")
        return (skeleton.name if _same_as_builtin(skeleton) else skeleton.to_json()), skeleton
    if isinstance(skeleton, str):
        return skeleton.strip(), _resolve(skeleton, where)
    raise InputError(f"{where}: skeleton must be a Skeleton, a built-in name or skeleton JSON, "
                     f"got {type(skeleton).__name__}")


def _resolve(text: str, where: str) -> Skeleton:
    try:
        return resolve_skeleton(text)
    except (KeyError, ValueError) as e:
        msg = e.args[0] if e.args else str(e)
        raise InputError(f"{where}: bad skeleton: {msg}") from None


# ---------------------------------------------------------------------------------- validation
def _numeric(arr: np.ndarray, key: str, where: str) -> np.ndarray:
    if arr.dtype.kind not in "biuf":
        raise InputError(f"{where}: {key!r} must be a numeric array, got dtype {arr.dtype}")
    return arr.astype(np.float64)


def _points(arr: Any, key: str, dims: int, J: int, sk_desc: str, where: str) -> np.ndarray:
    """``arr`` as float64 ``(frames >= 1, J, dims)``, or an InputError naming ``key``."""
    arr = _numeric(np.asarray(arr), key, where)
    if arr.ndim != 3 or arr.shape[-1] != dims:
        raise InputError(f"{where}: {key!r} must be (frames, joints, {dims}), got shape {arr.shape}")
    if arr.shape[1] != J:
        raise InputError(f"{where}: {key!r} has {arr.shape[1]} joints but {sk_desc}")
    if arr.shape[0] == 0:
        raise InputError(f"{where}: {key!r} has no frames")
    return arr


def _validate(raw: dict[str, Any], skeleton: Skeleton, where: str) -> dict[str, Any]:
    """Check the standard keys of ``raw`` against ``skeleton``; return float64 copies."""
    J = skeleton.num_joints
    sk_desc = f"skeleton {skeleton.name!r} ({J} joints)"
    out: dict[str, Any] = {"keypoints_2d": None, "confidence": None, "poses_3d": None,
                           "skeleton": skeleton, "fps": None}
    kp = raw.get("keypoints_2d")
    conf = raw.get("confidence")
    poses = raw.get("poses_3d")
    if kp is None and poses is None:
        raise InputError(f"{where}: has neither 'keypoints_2d' nor 'poses_3d'; a monocap file needs at least one")
    if kp is not None:
        kp = out["keypoints_2d"] = _points(kp, "keypoints_2d", 2, J, sk_desc, where)
    if conf is not None:
        if kp is None:
            raise InputError(f"{where}: 'confidence' given without 'keypoints_2d'")
        conf = _numeric(np.asarray(conf), "confidence", where)
        if conf.shape != kp.shape[:2]:
            raise InputError(f"{where}: 'confidence' must have shape {kp.shape[:2]} to match 'keypoints_2d', "
                             f"got {conf.shape}")
        if not np.isfinite(conf).all() or (conf < 0).any() or (conf > 1).any():
            raise InputError(f"{where}: 'confidence' values must be finite and in [0, 1] (0 = missing)")
        out["confidence"] = conf
    if kp is not None:
        visible = np.ones(kp.shape[:2], bool) if conf is None else conf > 0
        bad = ~np.isfinite(kp).all(-1) & visible
        if bad.any():
            t, j = np.argwhere(bad)[0]
            raise InputError(f"{where}: 'keypoints_2d' has {int(bad.sum())} non-finite coordinate(s) with "
                             f"confidence > 0 (first: frame {t}, joint {skeleton.joints[j]!r}); "
                             f"set their confidence to 0 to mark them missing")
    if poses is not None:
        poses = _points(poses, "poses_3d", 3, J, sk_desc, where)
        if not np.isfinite(poses).all():
            raise InputError(f"{where}: 'poses_3d' contains NaN or infinite values")
        if kp is not None and poses.shape[0] != kp.shape[0]:
            raise InputError(f"{where}: 'keypoints_2d' has {kp.shape[0]} frames but 'poses_3d' has {poses.shape[0]}")
        out["poses_3d"] = poses
    fps = raw.get("fps")
    if fps is not None:
        f = np.asarray(fps)
        if f.size != 1 or f.dtype.kind not in "biuf" or not np.isfinite(f).all() or float(f.reshape(())) <= 0:
            raise InputError(f"{where}: 'fps' must be one positive number, got {fps!r}")
        out["fps"] = float(f.reshape(()))
    return out


# ---------------------------------------------------------------------------------- save / load
def save_monocap_npz(path: str | os.PathLike, *, keypoints_2d: np.ndarray | None = None,
                     confidence: np.ndarray | None = None, poses_3d: np.ndarray | None = None,
                     skeleton: Skeleton | str, fps: float | None = None, **extra_arrays: Any) -> Path:
    """Validate and write a monocap ``.npz`` (compressed), atomically.

    Args:
        path: output file; written exactly under this name (no ``.npz`` is appended).
        keypoints_2d: ``(T, J, 2)`` pixels.
        confidence: ``(T, J)`` in [0, 1], 0 = missing (needs ``keypoints_2d``).
        poses_3d: ``(T, J, 3)`` metres.
        skeleton: a :class:`Skeleton`, a built-in name or skeleton JSON.  A skeleton equal to a
            built-in one is stored by name, any other as its JSON (``Skeleton.to_json()``).
        fps: frames per second.
        **extra_arrays: further arrays, stored under their names (numbers or strings only: object
            arrays would need pickle to read back).
    Returns:
        the written path.
    Raises:
        InputError: the same checks as :func:`load_monocap_npz`, before anything is written.

    Example:
        >>> import numpy as np, tempfile, pathlib
        >>> p = pathlib.Path(tempfile.mkdtemp()) / "walk.npz"
        >>> _ = save_monocap_npz(p, keypoints_2d=np.zeros((4, 17, 2)), skeleton="h36m17", fps=30)
        >>> d = load_monocap_npz(p)
        >>> d["keypoints_2d"].shape, d["skeleton"].name, d["fps"]
        ((4, 17, 2), 'h36m17', 30.0)
    """
    path = Path(path)
    where = f"save_monocap_npz({str(path)!r})"
    sk_text, sk = _skeleton_string(skeleton, where)
    checked = _validate({"keypoints_2d": keypoints_2d, "confidence": confidence, "poses_3d": poses_3d,
                         "fps": fps}, sk, where)
    arrays: dict[str, np.ndarray] = {"skeleton": np.asarray(sk_text)}
    for key in ("keypoints_2d", "confidence", "poses_3d"):
        if checked[key] is not None:
            arrays[key] = checked[key]
    if checked["fps"] is not None:
        arrays["fps"] = np.asarray(checked["fps"], dtype=np.float64)
    for key, value in extra_arrays.items():
        arr = np.asarray(value)
        if arr.dtype.hasobject:
            raise InputError(f"{where}: extra array {key!r} holds Python objects; only numeric or string "
                             f"arrays can be stored (files are read without pickle)")
        arrays[key] = arr
    # (numpy's stub: a key of **arrays could be savez_compressed's own allow_pickle flag)
    return atomic_write(path, lambda fh: np.savez_compressed(fh, **arrays))  # type: ignore[arg-type]


#: The largest array :func:`load_monocap_npz` allocates (a monocap file of 8 GiB would hold
#: ~30 million frames of 17 joints in float64, far more than any sequence).
MAX_ARRAY_BYTES = 8 << 30
#: Deflate never expands data more than 1032:1, so a deflated member cannot hold more.
_DEFLATE_MAX_RATIO = 1032


def _check_member(zf: zipfile.ZipFile, info: zipfile.ZipInfo, key: str, where: str) -> None:
    """Refuse a member before numpy allocates it: an object dtype (needs pickle), or a header whose
    shape needs more bytes than the member can hold or than :data:`MAX_ARRAY_BYTES`."""
    fmt = np.lib.format
    with zf.open(info) as fh:
        if fh.read(len(fmt.MAGIC_PREFIX)) != fmt.MAGIC_PREFIX:
            return      # not a .npy member; np.load returns its bytes (bounded by the member)
        fh.seek(0)
        try:
            version = fmt.read_magic(fh)
            if version == (1, 0):
                shape, _, dtype = fmt.read_array_header_1_0(fh)
            elif version == (2, 0):
                shape, _, dtype = fmt.read_array_header_2_0(fh)
            else:       # 3.0 (utf-8 field names) has no public reader; np.load checks it itself
                return
        except (ValueError, EOFError) as e:
            raise InputError(f"{where}: array {key!r} is damaged (bad .npy header: {e})".splitlines()[0]) from None
        data_start = fh.tell()
    if dtype.hasobject:
        raise InputError(f"{where}: array {key!r} holds pickled Python objects (dtype {dtype}); monocap files "
                         f"never do, so it is not read (allow_pickle=False)")
    nbytes = math.prod(shape) * dtype.itemsize
    if info.compress_type == zipfile.ZIP_STORED:
        room = min(info.file_size, info.compress_size)
    elif info.compress_type == zipfile.ZIP_DEFLATED:
        room = min(info.file_size, info.compress_size * _DEFLATE_MAX_RATIO + 1024)
    else:
        room = info.file_size
    room -= data_start
    if nbytes > room:
        raise InputError(f"{where}: array {key!r} claims shape {shape} of {dtype} ({nbytes:,} bytes) but its "
                         f"member holds at most {max(room, 0):,} bytes; the file is damaged or forged")
    if nbytes > MAX_ARRAY_BYTES:
        raise InputError(f"{where}: array {key!r} claims shape {shape} of {dtype} ({nbytes / 2**30:.1f} GiB), "
                         f"more than the {MAX_ARRAY_BYTES >> 30} GiB a monocap file may hold")


def _read_arrays(path: Path) -> dict[str, np.ndarray]:
    """Every array of the archive at ``path`` (allow_pickle=False); InputError naming the file."""
    where = str(path)
    try:
        z = np.load(path, allow_pickle=False)
    except FileNotFoundError:
        raise InputError(f"{where}: file not found") from None
    except IsADirectoryError:
        raise InputError(f"{where}: is a directory, not a monocap .npz file") from None
    except PermissionError:
        raise InputError(f"{where}: permission denied") from None
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, zlib.error) as e:
        # np.load reports a file that is neither .npy nor .npz as "pickled data"; say what it means.
        why = "not a zip archive" if isinstance(e, (ValueError, zipfile.BadZipFile)) else \
            ("truncated or corrupt" if isinstance(e, (EOFError, zlib.error)) else (getattr(e, "strerror", None) or type(e).__name__))
        raise InputError(f"{where}: not a readable .npz archive ({why}); give a monocap .npz (see the README, "
                         f"'monocap reconstruct')") from None
    if not isinstance(z, np.lib.npyio.NpzFile):
        raise InputError(f"{where}: is a single .npy array, not a monocap .npz archive")
    raw: dict[str, np.ndarray] = {}
    with z:
        assert z.zip is not None            # an NpzFile from np.load holds its open archive
        for info in z.zip.infolist():
            # np.load names a member "x.npy" as "x" (NpzFile.files)
            key = info.filename.removesuffix(".npy")
            try:
                _check_member(z.zip, info, key, where)
                raw[key] = z[key]
            except InputError:
                raise
            except ValueError as e:
                if "pickle" in str(e).lower():
                    raise InputError(f"{where}: array {key!r} holds pickled Python objects; monocap files "
                                     f"never do, so it is not read (allow_pickle=False)") from None
                raise InputError(f"{where}: array {key!r} is damaged ({e})".splitlines()[0]) from None
            except (OSError, EOFError, zipfile.BadZipFile, zlib.error) as e:
                raise InputError(f"{where}: array {key!r} is damaged ({type(e).__name__})") from None
    return raw


def load_monocap_npz(path: str | os.PathLike) -> dict[str, Any]:
    """Read and validate a monocap ``.npz`` (never with pickle).

    Returns:
        a dict with ``keypoints_2d`` ``(T, J, 2)`` float64 px or None, ``confidence`` ``(T, J)``
        float64 or None, ``poses_3d`` ``(T, J, 3)`` float64 metres or None, ``skeleton`` (a
        :class:`Skeleton`), ``fps`` (float or None), plus every extra array under its name.
        ``save_monocap_npz(p2, **load_monocap_npz(p1))`` copies a file.
    Raises:
        InputError: one line naming the file, if it cannot be read, is not an ``.npz`` archive,
            holds pickled objects, lacks ``skeleton``, has neither ``keypoints_2d`` nor
            ``poses_3d``, or has arrays whose shapes do not match the skeleton.
    """
    path = Path(path)
    where = str(path)
    raw = _read_arrays(path)
    if "skeleton" not in raw:
        raise InputError(f"{where}: no 'skeleton' entry; save with save_monocap_npz(..., skeleton=...) "
                         f"(a built-in name such as 'h36m17' or skeleton JSON)")
    sk_arr = raw.pop("skeleton")
    if sk_arr.shape != () or sk_arr.dtype.kind not in "US":
        raise InputError(f"{where}: 'skeleton' must be a single string, got a {sk_arr.dtype} array of shape {sk_arr.shape}")
    sk_text = sk_arr.item()
    if isinstance(sk_text, bytes):
        sk_text = sk_text.decode("utf-8")
    skeleton = _resolve(sk_text, where)
    out = _validate(raw, skeleton, where)
    for key, value in raw.items():
        if key not in STANDARD_KEYS:
            out[key] = value
    return out


def load_observations(path: str | os.PathLike) -> Observations:
    """The 2D keypoints of a monocap ``.npz`` as :class:`~monocap.observations.Observations`
    (``keypoints_2d``, ``confidence``, ``skeleton``, ``fps``).

    Raises:
        InputError: not a valid monocap file, or one without ``keypoints_2d``.
    """
    d = load_monocap_npz(path)
    if d["keypoints_2d"] is None:
        raise InputError(f"{path}: no 'keypoints_2d' (2D keypoints) in this monocap file")
    return Observations(d["keypoints_2d"], d["confidence"], d["skeleton"], d["fps"])
