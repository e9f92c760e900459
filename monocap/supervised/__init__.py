"""A fully supervised 2D->3D baseline in the style of Martinez et al. 2017, for the thesis's claim
(Ch. 5) that RepNet's weak supervision generalises better than supervised training.

``model`` (the network), ``data`` (paired Human3.6M sets), ``store`` (model files), ``lift``
(inference with RepNet's lifter interface; ``lift.FORMATS`` registers the file format), ``train``
(the training step, on the loop RepNet's trainer uses: :mod:`monocap.repnet.loop`), ``cli``
(``monocap train supervised``).  ``--method supervised`` is
:func:`monocap.lifters.reconstruct_supervised`.  Importing this package imports no torch.
"""
