"""``monocap batch INPUT... -o OUTDIR``: ``monocap lift`` over many inputs, on a local process pool
(``--engine local``, the default) or a Ray cluster (``--engine ray``, :mod:`monocap.batch_ray`).

The engine-independent part, one module a concept, each importing only those listed before it:

* :mod:`~monocap.batch.ledger`   ``OUTDIR/batch.jsonl``, its fields, and skip / retry;
* :mod:`~monocap.batch.items`    the items of the inputs (files, folders, ``@list.txt``) and their
  output folders ``OUTDIR/<stem>/``;
* :mod:`~monocap.batch.folders`  an item's output folder replaced whole, leftovers of killed workers;
* :mod:`~monocap.batch.options`  the lift options as the ledger and the workers carry them;
* :mod:`~monocap.batch.worker`   a worker process (models loaded once) and one item;
* :mod:`~monocap.batch.local`    the local process pool (:class:`LocalEngine`);
* :mod:`~monocap.batch.run`      one run: discover, skip, run on an engine, write the ledger.

Engines have ``start(job, fn)`` (workers up and warm), ``run(items, on_record)`` and ``close()``.
"""
from .items import Item, assign_stems, discover_items
from .ledger import LEDGER_NAME, Ledger, is_complete
from .local import LocalEngine
from .options import lift_options
from .run import BatchSummary, run_batch
from .worker import init_worker, process_item

__all__ = ["Item", "Ledger", "LocalEngine", "BatchSummary", "discover_items", "assign_stems", "lift_options",
           "is_complete", "init_worker", "process_item", "run_batch",
           "LEDGER_NAME"]
