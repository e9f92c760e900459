"""RepNet networks (thesis Ch. 5): pose and camera regressors, reprojection layer, KCS critic.

* :class:`PoseCameraNet` maps a normalised 2D pose ``(B, J, 2)`` to a 3D pose ``X`` ``(B, J, 3)``
  and a weak-perspective camera ``K`` ``(B, 2, 3)`` (Sec. 5.2).  Two layouts:

  - ``architecture="thesis"``: two separate branches, each an input layer, two residual blocks
    of two 1000-unit layers and an output layer (Sec. 5.2 as printed);
  - ``architecture="released"``: the author's released code, an input layer and one residual
    block shared by both heads, then two residual blocks (plus one more dense layer for the pose)
    per head.
* :func:`reproject` is the parameter-free reprojection layer ``W' = K X`` (Eq. 5.1).
* :class:`Critic` has a plain fully connected path and a KCS path ``Psi = B^T B``,
  ``B = X C`` with ``C`` the skeleton's bone matrix from :mod:`monocap.skeleton` (Eqs. 5.3-5.7);
  ``kcs=False`` drops the KCS path (the thesis's RepNet-noKCS ablation).
* :func:`camera_loss` is Eq. 5.10, :func:`reprojection_loss` Eq. 5.2, each with the thesis's
  Frobenius norm or the released code's L1 form.

Joint layout: poses are ``(B, J, 3)`` (joint-major), cameras act as ``W' = X K^T``.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, fields

import numpy as np
import torch
from torch import nn

__all__ = ["RepNetConfig", "PoseCameraNet", "Critic", "reproject", "kcs_matrix", "camera_loss",
           "reprojection_loss", "ARCHITECTURES", "NORMS"]

ARCHITECTURES = ("released", "thesis")
NORMS = ("l1", "fro")


@dataclass(frozen=True)
class RepNetConfig:
    """Network hyper-parameters (stored in every model file).

    Attributes:
        num_joints: J of the skeleton.
        architecture: ``"released"`` (shared residual block, default) or ``"thesis"``.
        hidden: width of the regressors' layers (1000 in the thesis).
        slope: leaky-ReLU negative slope (0.3, Keras's default, which the released code uses).
        kcs: critic with the KCS path.
        critic_hidden: width of the critic's plain path and merge layer (100).
        kcs_hidden: width of the layers after the KCS layer (thesis text 100, released code 1000).
        root: root joint; the pose output is centred on it (training poses are root-centred, so this
            parameter-free step only removes three meaningless outputs).
        pose_scale: the networks work on 3D poses multiplied by this (metres x pose_scale), so
            that 3D coordinates have about unit spread like the normalised 2D input; the critic's
            1-Lipschitz constraint and the gradient penalty then act at the scale they were made
            for.  :class:`~monocap.repnet.lift.RepNetLifter` divides it out again.
        upright: the network takes its 2D input rotated in the image plane so that the torso
            points up (:func:`monocap.repnet.data.upright_rotation`) and its camera output is
            rotated back, so an in-plane rotation of the image (a tilted camera, an inverted
            athlete) leaves the lifted pose exactly unchanged instead of being an input the
            network must have seen.  False in the models trained before this option.
    """

    num_joints: int = 17
    architecture: str = "released"
    hidden: int = 1000
    slope: float = 0.3
    kcs: bool = True
    critic_hidden: int = 100
    kcs_hidden: int = 100
    root: int = 0
    pose_scale: float = 1.0
    upright: bool = False

    def __post_init__(self):
        if self.architecture not in ARCHITECTURES:
            raise ValueError(f"architecture must be one of {ARCHITECTURES}, got {self.architecture!r}")
        if self.num_joints < 2 or self.hidden < 1 or self.critic_hidden < 1 or self.kcs_hidden < 1:
            raise ValueError(f"invalid RepNetConfig {self}")

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> "RepNetConfig":
        names = {f.name for f in fields(cls)}
        unknown = set(d) - names
        if unknown:
            raise ValueError(f"unknown RepNet config key(s): {', '.join(sorted(unknown))}")
        return cls(**d)


class _Residual(nn.Module):
    """``act(x + L2(act(L1(x))))``: a residual block of two dense layers (released code's form)."""

    def __init__(self, width: int, slope: float):
        super().__init__()
        self.l1 = nn.Linear(width, width)
        self.l2 = nn.Linear(width, width)
        self.act = nn.LeakyReLU(slope)

    def forward(self, x):
        return self.act(x + self.l2(self.act(self.l1(x))))


def _dense(i: int, o: int, slope: float) -> nn.Sequential:
    return nn.Sequential(nn.Linear(i, o), nn.LeakyReLU(slope))


class PoseCameraNet(nn.Module):
    """The generator: normalised 2D ``(B, J, 2)`` -> ``X (B, J, 3)``, ``K (B, 2, 3)``."""

    def __init__(self, cfg: RepNetConfig):
        super().__init__()
        self.cfg = cfg
        J, h, a = cfg.num_joints, cfg.hidden, cfg.slope
        if cfg.architecture == "released":
            self.shared: nn.Module = nn.Sequential(_dense(2 * J, h, a), _Residual(h, a))
            self.pose = nn.Sequential(_Residual(h, a), _Residual(h, a), _dense(h, h, a), nn.Linear(h, 3 * J))
            self.camera = nn.Sequential(_Residual(h, a), _Residual(h, a), nn.Linear(h, 6))
        else:
            self.shared = nn.Identity()
            self.pose = nn.Sequential(_dense(2 * J, h, a), _Residual(h, a), _Residual(h, a), nn.Linear(h, 3 * J))
            self.camera = nn.Sequential(_dense(2 * J, h, a), _Residual(h, a), _Residual(h, a), nn.Linear(h, 6))

    def forward(self, w2d: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        B, J = w2d.shape[0], self.cfg.num_joints
        f = self.shared(w2d.reshape(B, 2 * J))
        X = self.pose(f).reshape(B, J, 3)
        r = self.cfg.root
        return X - X[:, r:r + 1], self.camera(f).reshape(B, 2, 3)


def reproject(X: torch.Tensor, K: torch.Tensor) -> torch.Tensor:
    """Reprojection layer, Eq. 5.1: ``W' = K X`` for ``X (B, J, 3)``, ``K (B, 2, 3)`` -> ``(B, J, 2)``."""
    return X @ K.transpose(-1, -2)


def kcs_matrix(X: torch.Tensor, C: torch.Tensor) -> torch.Tensor:
    """KCS layer, Eqs. 5.6-5.7: ``Psi = B^T B`` with ``B = X^T C`` (bones as columns), ``(B, b, b)``."""
    bones = X.transpose(-1, -2) @ C          # (B, 3, b)
    return bones.transpose(-1, -2) @ bones


class Critic(nn.Module):
    """WGAN critic on 3D poses ``(B, J, 3)`` with a plain path and (optionally) a KCS path (Fig. 5.3)."""

    C: torch.Tensor                     # buffer: the skeleton's joints->bones matrix (J, B)

    def __init__(self, cfg: RepNetConfig, C: np.ndarray):
        super().__init__()
        self.cfg = cfg
        J, h, a = cfg.num_joints, cfg.critic_hidden, cfg.slope
        C = np.asarray(C, dtype=np.float32)
        if C.shape[0] != J:
            raise ValueError(f"bone matrix C has {C.shape[0]} rows, the network {J} joints")
        self.register_buffer("C", torch.from_numpy(C.copy()))
        self.act = nn.LeakyReLU(a)
        self.p1, self.p2, self.p3, self.p4 = (nn.Linear(3 * J, h), nn.Linear(h, h), nn.Linear(h, h),
                                              nn.Linear(h, h))
        merged = h
        if cfg.kcs:
            b, hk = C.shape[1], cfg.kcs_hidden
            self.k1, self.k2, self.k3 = nn.Linear(b * b, hk), nn.Linear(hk, hk), nn.Linear(hk, hk)
            merged += hk
        self.out = nn.Sequential(nn.Linear(merged, h), nn.LeakyReLU(a), nn.Linear(h, 1))

    def forward(self, X: torch.Tensor) -> torch.Tensor:
        act = self.act
        d1 = act(self.p1(X.reshape(X.shape[0], -1)))
        d3 = act(d1 + self.p3(act(self.p2(d1))))
        feats = [self.p4(d3)]
        if self.cfg.kcs:
            psi = kcs_matrix(X, self.C).reshape(X.shape[0], -1)
            k1 = act(self.k1(psi))
            feats.append(k1 + self.k3(act(self.k2(k1))))
        return self.out(torch.cat(feats, dim=1)).squeeze(1)


def _norm(M: torch.Tensor, norm: str, dims) -> torch.Tensor:
    if norm == "fro":
        return torch.sqrt((M * M).sum(dims) + 1e-20)
    if norm == "l1":
        return M.abs().sum(dims)
    raise ValueError(f"norm must be one of {NORMS}, got {norm!r}")


def camera_loss(K: torch.Tensor, norm: str = "fro") -> torch.Tensor:
    """Eq. 5.10, per sample: ``|| 2 K K^T / trace(K K^T) - I ||`` (zero iff K is a scaled rotation)."""
    M = K @ K.transpose(-1, -2)
    tr = M.diagonal(dim1=-2, dim2=-1).sum(-1).clamp_min(1e-12)
    eye = torch.eye(2, dtype=K.dtype, device=K.device)
    return _norm(2.0 * M / tr[:, None, None] - eye, norm, (-2, -1))


def reprojection_loss(W: torch.Tensor, X: torch.Tensor, K: torch.Tensor, weights: torch.Tensor,
                      norm: str = "fro") -> torch.Tensor:
    """Eq. 5.2, per sample: ``|| (W - K X) * weights ||`` with per-joint ``weights (B, J)`` (0 = missing).

    ``"l1"`` is the released code's mean absolute error over the ``2 J`` coordinates.
    """
    R = (W - reproject(X, K)) * weights[..., None]
    if norm == "l1":
        return R.abs().sum((-2, -1)) / (2 * W.shape[-2])
    return _norm(R, norm, (-2, -1))
