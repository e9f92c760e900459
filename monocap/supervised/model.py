"""The supervised baseline's network (Martinez, Hossain, Romero, Little, "A simple yet effective
baseline for 3d human pose estimation", ICCV 2017): a linear layer to ``hidden`` units, ``blocks``
residual blocks of two ``[linear, batch norm, ReLU, dropout]`` layers, and a linear layer to the
3D pose; trained with the mean squared error on standardised 3D coordinates.

Unlike RepNet this needs **paired** data: every 2D pose with its own 3D pose in that camera's
frame.  Input and output conventions are RepNet's, so the two lifters are comparable:

* input: the 2D pose normalised as in Sec. 5.6 (:func:`monocap.repnet.data.normalise_2d`: centred
  at the root, divided by the std of its visible coordinates; missing and ignored joints are 0);
* output: a root-relative 3D pose in the **camera frame**, metres (the network learns the training
  people's size: the 2D normalisation removes the image scale).
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, fields

import torch
from torch import nn

__all__ = ["SupervisedConfig", "SupervisedNet"]


@dataclass(frozen=True)
class SupervisedConfig:
    """Network hyper-parameters (stored in every model file).

    Attributes:
        num_joints: J (input ``2 J``, output ``3 J``).
        hidden: width of every hidden layer (Martinez: 1024).
        blocks: residual blocks of two ``[linear, BN, ReLU, dropout]`` layers (Martinez: 2).
        dropout: dropout probability (Martinez: 0.5).
        root: root joint; the output is centred on it.
        upright: the 2D input is turned upright first and the output's x, y turned back
            (:func:`monocap.repnet.data.upright_rotation`; as RepNet's option of that name), so an
            in-plane rotation of the image rotates the output about the viewing axis and nothing else.
    """

    num_joints: int = 17
    hidden: int = 1024
    blocks: int = 2
    dropout: float = 0.5
    root: int = 0
    upright: bool = False

    def __post_init__(self):
        if self.num_joints < 2 or self.hidden < 1 or self.blocks < 0 or not 0.0 <= self.dropout < 1.0 \
                or not 0 <= self.root < self.num_joints:
            raise ValueError(f"invalid SupervisedConfig {self}")

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> SupervisedConfig:
        unknown = set(d) - {f.name for f in fields(cls)}
        if unknown:
            raise ValueError(f"unknown supervised config key(s): {', '.join(sorted(unknown))}")
        return cls(**d)


def _layer(i: int, o: int, p: float) -> nn.Sequential:
    return nn.Sequential(nn.Linear(i, o), nn.BatchNorm1d(o), nn.ReLU(), nn.Dropout(p))


class _Block(nn.Module):
    """``x + layer2(layer1(x))`` (Martinez Fig. 1)."""

    def __init__(self, h: int, p: float):
        super().__init__()
        self.body = nn.Sequential(_layer(h, h, p), _layer(h, h, p))

    def forward(self, x):
        return x + self.body(x)


class SupervisedNet(nn.Module):
    """Normalised 2D ``(B, J, 2)`` -> root-relative camera-frame 3D ``(B, J, 3)`` metres.

    The last layer predicts standardised coordinates; the buffers ``out_mean``/``out_std``
    ``(3 J,)`` (training-set statistics, stored in the file) map them to metres.
    """

    out_mean: torch.Tensor
    out_std: torch.Tensor

    def __init__(self, cfg: SupervisedConfig):
        super().__init__()
        self.cfg = cfg
        J, h, p = cfg.num_joints, cfg.hidden, cfg.dropout
        self.inp = _layer(2 * J, h, p)
        self.blocks = nn.Sequential(*[_Block(h, p) for _ in range(cfg.blocks)])
        self.out = nn.Linear(h, 3 * J)
        self.register_buffer("out_mean", torch.zeros(3 * J))
        self.register_buffer("out_std", torch.ones(3 * J))

    def standardised(self, w2d: torch.Tensor) -> torch.Tensor:
        """The raw output ``(B, 3 J)`` (standardised coordinates; the training loss acts on these)."""
        if w2d.ndim != 3 or w2d.shape[1:] != (self.cfg.num_joints, 2):
            raise ValueError(f"SupervisedNet: expected (B, {self.cfg.num_joints}, 2) input, got {tuple(w2d.shape)}")
        return self.out(self.blocks(self.inp(w2d.reshape(w2d.shape[0], -1))))

    def forward(self, w2d: torch.Tensor) -> torch.Tensor:
        y = self.standardised(w2d) * self.out_std + self.out_mean
        X = y.reshape(w2d.shape[0], self.cfg.num_joints, 3)
        r = self.cfg.root
        return X - X[:, r:r + 1]
