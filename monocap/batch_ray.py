"""``monocap batch --engine ray``: the items of :mod:`monocap.batch` on a Ray cluster.

Ray (the ``cluster`` extra, ``pip install 'monocap[cluster]'``) is imported only here, and only when
this engine is used.  ``--ray-address`` (or ``$RAY_ADDRESS``) connects to a running cluster
(``ray start --head`` on one machine, ``ray start --address HEAD:6379`` on the others); without
either, a local Ray instance with ``--workers`` CPUs is started and stopped again.

Each worker is an actor (one CPU) that loads the models once (:func:`monocap.batch.worker.init_worker`)
and lifts one item per call (:func:`monocap.batch.worker.process_item`), so a bad input comes back as a
``failed`` record like on the local pool.  The driver keeps every actor busy, giving the next item
to whichever finishes first, and writes the ledger.  An actor whose process dies (killed, out of
memory, its node lost) is restarted by Ray, on another node if its own is gone, and the call is
retried (``max_task_retries``) up to ``max_retries`` times; after that the item fails with the
reason.  Inputs and OUTDIR must be on a file system every node mounts at the same path.
"""
from __future__ import annotations

import logging
import os
from collections import deque
from typing import Callable, Sequence

from .batch.items import Item
from .batch.worker import failed_record, init_worker, one_line_error, process_item
from .errors import InputError

__all__ = ["RayEngine", "require_ray"]

RAY_HINT = "pip install 'monocap[cluster]' (Ray) or use --engine local"


def require_ray():
    """The ``ray`` module, or an :class:`InputError` saying how to install it."""
    try:
        import ray
    except ImportError as e:
        raise InputError(f"--engine ray needs Ray, which is not installed ({e}); {RAY_HINT}") from None
    return ray


class _LiftWorker:
    """The actor: one worker process with its models loaded, one item per :meth:`run` call."""

    def __init__(self, job: dict, fn: Callable):
        self.job, self.fn = job, fn
        init_worker(job)

    def ready(self) -> str:
        from .batch.worker import worker_id
        return worker_id()

    def run(self, item: dict) -> dict:
        return self.fn(item, self.job)


class RayEngine:
    """Ray actors on an existing cluster (``address``, else ``$RAY_ADDRESS``) or on a local instance.

    ``workers``: actors (default: the cluster's CPUs); ``max_retries``: retries of an item whose
    worker process dies.  A Ray instance that is already initialised in this process is used as it is
    (and left running).
    """

    name = "ray"

    def __init__(self, address: str | None = None, workers: int | None = None, max_retries: int = 2):
        self.ray = require_ray()
        self.address = address or os.environ.get("RAY_ADDRESS") or None
        self.workers = workers
        self.max_retries = max_retries
        self._actors: list = []
        self._started_ray = False
        self._n: int | None = None
        self.start_timeout_s = 600.0

    def describe(self) -> str:
        where = f"Ray cluster at {self.address}" if self.address else "local Ray instance"
        return f"{where}, {self._n or self.workers or '?'} worker(s)"

    def _connect(self) -> None:
        ray = self.ray
        if ray.is_initialized():
            return
        kw = dict(include_dashboard=False, log_to_driver=False, logging_level=logging.WARNING)
        try:
            if self.address:
                ray.init(address=self.address, log_to_driver=False, logging_level=logging.WARNING)
            else:
                # Ray starts its workers at nice 15 so that its own daemons keep their CPU; on an instance of
                # its own the batch is the only work, and the workers run at the local pool's priority
                # (at nice 15 a worker yields its core to anything else running on the machine)
                cfg = {} if "RAY_worker_niceness" in os.environ else {"_system_config": {"worker_niceness": 0}}
                ray.init(num_cpus=self.workers or os.cpu_count() or 1, **kw, **cfg)
        except (ConnectionError, TimeoutError, RuntimeError, ValueError) as e:
            where = f"the Ray cluster at {self.address}" if self.address else "a local Ray instance"
            raise InputError(f"--engine ray: cannot start or reach {where}: {one_line_error(e)}") from None
        self._started_ray = True

    def start(self, job: dict, fn: Callable = process_item, n_items: int | None = None) -> None:
        """Connect, create the actors and wait until each has loaded its models."""
        ray = self.ray
        self._connect()
        cpus = float(ray.cluster_resources().get("CPU", 1))
        n = self.workers or max(int(cpus), 1)
        if n_items:
            n = min(n, n_items)
        self._n = n
        # more workers than CPUs (asked for): share the CPUs, or the extra actors would never be placed
        per = 1.0 if n <= cpus else cpus / n
        actor = ray.remote(_LiftWorker).options(num_cpus=per, max_restarts=-1, max_task_retries=self.max_retries)
        self._actors = [actor.remote(job, fn) for _ in range(n)]
        refs = [a.ready.remote() for a in self._actors]
        ready, _ = ray.wait(refs, num_returns=len(refs), timeout=self.start_timeout_s)
        if len(ready) < len(refs):
            raise InputError(f"--engine ray: {len(refs) - len(ready)} of {len(refs)} worker(s) did not start within "
                             f"{self.start_timeout_s:.0f} s (is the cluster short of CPUs or memory? `ray status` "
                             f"shows it); give fewer --workers")
        ray.get(ready)             # a worker that failed to start raises here

    def run(self, items: Sequence[Item], on_record: Callable[[dict, int | None], None]) -> None:
        """Lift ``items``, the next one to each actor that finishes; ``on_record`` as each comes back."""
        ray = self.ray
        queue = deque(it.as_dict() for it in items)
        idle = list(self._actors)
        pending: dict = {}
        while queue or pending:
            while idle and queue:
                a, it = idle.pop(), queue.popleft()
                pending[a.run.remote(it)] = (a, it)
            done, _ = ray.wait(list(pending), num_returns=1)
            for ref in done:
                a, it = pending.pop(ref)
                try:
                    rec = ray.get(ref)
                    tries = None
                except ray.exceptions.RayActorError as e:
                    tries = 1 + self.max_retries
                    rec = failed_record(it, f"worker process died on each of {tries} attempt(s) "
                                            f"({_first_line(e)})")
                except ray.exceptions.RayError as e:          # fn raised: a bug, not the input
                    rec = failed_record(it, f"internal error in the Ray worker: {_first_line(e)}")
                on_record(rec, tries)
                idle.append(a)

    def close(self, graceful: bool = True) -> None:
        ray = self.ray
        for a in self._actors:
            try:
                ray.kill(a)
            except Exception:       # already gone
                pass
        self._actors = []
        if self._started_ray:
            ray.shutdown()
            self._started_ray = False

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _first_line(e: BaseException) -> str:
    lines = [s.strip() for s in str(e).splitlines() if s.strip()]
    return (lines[0] if lines else type(e).__name__)[:300]
