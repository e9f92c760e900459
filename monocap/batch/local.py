"""``monocap batch --engine local`` (the default): a process pool on this machine.

A worker process that dies (killed, segfault) has its item retried on a fresh worker up to
``max_retries`` times.
"""
from __future__ import annotations

import os
import signal
import time
from collections import deque
from typing import Callable, Sequence

from ..errors import Terminated
from ..methods.base import single_thread_environment
from .items import Item
from .worker import failed_record, init_worker, process_item, worker_id

__all__ = ["LocalEngine"]


def _raise_terminated(signum, frame):
    raise Terminated()


def _local_worker_main(conn, job: dict, fn: Callable) -> None:
    # Ctrl-C reaches the whole process group: the driver decides, and ends the workers with SIGTERM,
    # which unwinds (temporary folders removed) instead of killing
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _raise_terminated)
    try:
        init_worker(job)
        conn.send(("ready", worker_id()))
        while True:
            item = conn.recv()
            if item is None:
                break
            conn.send(("done", fn(item, job)))
    except (EOFError, BrokenPipeError, Terminated):
        pass


def _exit_reason(code: int | None) -> str:
    if code is not None and code < 0:
        try:
            return f"killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"killed by signal {-code}"
    return f"exit status {code}"


class _Proc:
    def __init__(self, process, conn):
        self.process, self.conn = process, conn
        self.item: dict | None = None
        self.ready = False
        self.id: str | None = None


class LocalEngine:
    """A process pool on this machine: ``workers`` spawned processes (default: the CPU count), each
    warmed once (:func:`init_worker`) and fed one item at a time.  A worker that dies is replaced, and
    its item retried on the new one up to ``max_retries`` times (then it fails with the reason)."""

    name = "local"

    def __init__(self, workers: int | None = None, max_retries: int = 2):
        self.workers = workers or os.cpu_count() or 1
        self.max_retries = max_retries
        self._procs: list[_Proc] = []
        self._job: dict | None = None
        self._fn: Callable | None = None

    def describe(self) -> str:
        return f"local process pool, {self.workers} worker(s)"

    def _spawn(self) -> _Proc:
        import multiprocessing as mp
        ctx = mp.get_context("spawn")
        parent, child = ctx.Pipe()
        with single_thread_environment():      # seen by the child before it imports numpy
            p = ctx.Process(target=_local_worker_main, args=(child, self._job, self._fn), daemon=True,
                            name="monocap-batch-worker")
            p.start()
        child.close()
        return _Proc(p, parent)

    def start(self, job: dict, fn: Callable = process_item, n_items: int | None = None) -> None:
        """Start ``min(workers, n_items)`` workers and wait until each has loaded its models."""
        from multiprocessing.connection import wait
        self._job, self._fn = job, fn
        n = min(self.workers, n_items) if n_items else self.workers
        self._procs = [self._spawn() for _ in range(max(n, 1))]
        waiting = list(self._procs)
        while waiting:
            ready = wait([w.conn for w in waiting] + [w.process.sentinel for w in waiting])
            for w in list(waiting):
                if w.conn in ready or w.process.sentinel in ready:
                    try:
                        _, w.id = w.conn.recv()
                        w.ready = True
                    except (EOFError, OSError):
                        w.process.join()
                        raise RuntimeError(f"a batch worker died while starting ({_exit_reason(w.process.exitcode)})")
                    waiting.remove(w)

    def run(self, items: Sequence[Item], on_record: Callable[[dict, int | None], None]) -> None:
        """Lift ``items``; ``on_record(record, attempts)`` is called in the driver as each one finishes."""
        from multiprocessing.connection import wait
        queue = deque(it.as_dict() for it in items)
        attempts: dict[str, int] = {}

        def feed(w: _Proc) -> None:
            while queue:
                it = queue.popleft()
                attempts[it["input"]] = attempts.get(it["input"], 0) + 1
                w.item = it
                try:
                    w.conn.send(it)
                    return
                except (BrokenPipeError, OSError):      # it died after its last item: not this item's fault
                    attempts[it["input"]] -= 1
                    queue.appendleft(it)
                    w.item = None
                    died(w)
                    return

        def died(w: _Proc) -> None:
            w.process.join()
            reason = _exit_reason(w.process.exitcode)
            it, w.item = w.item, None
            self._procs.remove(w)
            w.conn.close()
            if it is not None:
                if attempts[it["input"]] <= self.max_retries:
                    queue.appendleft(it)
                else:
                    on_record(failed_record(it, f"worker process died ({reason}) on each of {attempts[it['input']]} "
                                                f"attempt(s)", w.id), attempts[it["input"]])
            if queue:
                nw = self._spawn()
                self._procs.append(nw)
                feed(nw)

        for w in list(self._procs):
            feed(w)
        while any(w.item is not None for w in self._procs):
            busy = [w for w in self._procs if w.item is not None]
            ready = wait([w.conn for w in busy] + [w.process.sentinel for w in busy])
            for w in busy:
                if w.conn not in ready and w.process.sentinel not in ready:
                    continue
                try:
                    msg = w.conn.recv() if w.conn.poll() else None
                except (EOFError, OSError):
                    msg = None
                if msg is None:
                    died(w)
                    continue
                if msg[0] == "ready":          # a replacement worker finished loading
                    w.id, w.ready = msg[1], True
                    continue
                it, w.item = w.item, None
                assert it is not None           # w was busy: it has an item
                on_record(msg[1], attempts[it["input"]])
                feed(w)

    def close(self, graceful: bool = True) -> None:
        """Stop the workers: after their current item (``graceful``), else at once (SIGTERM)."""
        for w in self._procs:
            try:
                w.conn.send(None)
            except (BrokenPipeError, OSError):
                pass
        deadline = time.monotonic() + (10 if graceful else 0)
        for w in self._procs:
            w.process.join(max(deadline - time.monotonic(), 0.1))
            if w.process.is_alive():
                w.process.terminate()           # SIGTERM: the worker unwinds and removes its temporary folder
                w.process.join(5)
            if w.process.is_alive():
                w.process.kill()
                w.process.join()
            w.conn.close()
        self._procs = []

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
