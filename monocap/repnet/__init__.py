"""RepNet (thesis Ch. 5): weakly supervised single-frame 2D->3D lifting in PyTorch.

``model`` (networks and losses), ``data`` (Sec. 5.6 preprocessing, Human3.6M sets), ``train``
(WGAN-GP training), ``loop`` (the training loop it shares with the supervised baseline,
:mod:`monocap.supervised`), ``store`` (safetensors model files and checkpoints, of both),
``trainargs`` (the common ``monocap train`` flags), ``lifter`` / ``lift`` (inference; ``lift.FORMATS``
registers RepNet's file format).  ``--method repnet`` is :func:`monocap.lifters.reconstruct_repnet`,
above this package and :mod:`monocap.supervised`; nothing here imports either.
"""
