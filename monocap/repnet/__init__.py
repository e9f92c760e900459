"""RepNet (thesis Ch. 5): weakly supervised single-frame 2D->3D lifting in PyTorch.

``model`` (networks and losses), ``data`` (Sec. 5.6 preprocessing, Human3.6M sets), ``train``
(WGAN-GP training), ``loop`` (the training loop it shares with the supervised baseline,
:mod:`monocap.supervised`), ``store`` (safetensors model files and checkpoints, of both),
``trainargs`` (the common ``monocap train`` flags), ``lifter`` / ``lift`` (inference), ``method``
(``monocap reconstruct --method repnet``: :func:`monocap.repnet.method.reconstruct_repnet`).
"""
