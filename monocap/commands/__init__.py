"""The ``monocap`` commands, one module a group, each owning its sub-parsers (``add_parser(sub)``)
and their ``run*(args) -> exit status`` functions; :mod:`monocap.cli` assembles and dispatches
them and owns the one error path (a command raises :class:`~monocap.errors.InputError`).

* :mod:`.reconstruct` -- ``reconstruct`` (flags built from the methods' option dataclasses) and ``evaluate``;
* :mod:`.demo` -- ``demo`` and ``skeletons``;
* :mod:`.basis` -- ``basis fit`` and ``classify`` (thesis Sec. 4.1);
* :mod:`.plot` -- ``plot``;
* :mod:`.lift` -- ``lift`` (:func:`monocap.pipeline.run_lift`).

Importing them imports no torch (and no reader or plotting library): each ``run`` imports what it needs.
"""
