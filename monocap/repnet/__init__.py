"""RepNet (thesis Ch. 5): weakly supervised single-frame 2D->3D lifting in PyTorch.

``model`` (networks and losses), ``data`` (Sec. 5.6 preprocessing, Human3.6M sets), ``train``
(WGAN-GP training), ``store`` (safetensors model files and checkpoints), ``lift`` (inference).
The method for ``monocap reconstruct --method repnet`` is :func:`monocap.methods.repnet.reconstruct_repnet`.
"""
