"""The supervised baseline behind the common ``reconstruct`` interface (``--method supervised``):
RepNet's adapter (:func:`monocap.repnet.method.reconstruct_repnet`) with the shipped supervised
model, so the input handling and the output are the same.  Importing this imports no torch."""
from __future__ import annotations

from ..errors import InputError
from ..methods.base import Reconstruction
from ..repnet.method import reconstruct_repnet
from ..skeleton import Skeleton

__all__ = ["reconstruct_supervised"]


def reconstruct_supervised(keypoints_2d, skeleton: Skeleton, confidence=None, *, model=None,
                           batch_size: int = 8192) -> Reconstruction:
    """Lift frame by frame with the shipped supervised baseline (Martinez et al. 2017 recipe, trained
    on paired Human3.6M data; ``monocap/models/MODEL_CARD.md``) or another supervised ``model``
    file: :func:`~monocap.repnet.method.reconstruct_repnet` with that model (the same input handling
    and output)."""
    if model is None:
        try:
            from ..repnet.lift import default_supervised_path
        except ImportError as e:
            raise InputError(f"--method supervised needs PyTorch ({e}); pip install torch==2.13.0") from None
        model = default_supervised_path()
    return reconstruct_repnet(keypoints_2d, skeleton, confidence, model=model, batch_size=batch_size)
