"""Many episodes in flight: threads in this process, or threads in each of several processes.

An episode that waits on a model server holds no core (the asynchronous client waits on the
model loop, :mod:`quarc.models.aio`), so one process can run ``concurrency`` episodes at once in
threads while MuJoCo steps and renders the others (MuJoCo releases the GIL in its C calls). At
most one episode per core computes at once (:mod:`quarc.gate`, ``$QUARC_SLOTS``): tens of threads
contending for the GIL made each episode cost a third more CPU at 32 in flight (docs/PERFORMANCE.md).
With ``workers`` processes each runs ``concurrency`` threads: ``workers x concurrency`` episodes in
flight in all. Rows come back as episodes finish (the order of ``results.jsonl`` is the order of
completion, as with ``--workers``); no new episode starts once ``stop()`` is true.
"""

from __future__ import annotations

import multiprocessing as mp
import queue
import threading
from collections.abc import Callable, Iterable, Iterator

from quarc.errors import QuarcError
from quarc.gate import Gate, computing

_POLL_S = 0.5


def _feed(todo: Iterable, capacity: int, stop, feed, done, idle=lambda: None) -> Iterator:
    """Keep up to ``capacity`` keys of ``todo`` in ``feed`` and yield the rows that come back on
    ``done``, until every key fed has come back; no new key once ``stop()`` is true. ``idle()``
    runs while no row comes (it may raise: a worker that died)."""
    keys = iter(todo)
    pending = 0
    while True:
        while pending < capacity and not stop():
            key = next(keys, None)
            if key is None:
                break
            feed.put(key)
            pending += 1
        if not pending:
            return
        while True:
            try:
                row = done.get(timeout=_POLL_S)  # a timeout, so that Ctrl-C is taken at once
                break
            except queue.Empty:
                idle()
        pending -= 1
        yield row


def _worker(run: Callable, feed, done, k: int, slots: int) -> Callable:
    """The body of each of ``k`` threads: ``run`` the keys of ``feed`` and put their rows on
    ``done``; with several threads and ``slots``, each episode computes holding a slot of one
    :class:`quarc.gate.Gate` of the threads (0: none)."""
    gate = Gate(slots) if k > 1 and slots > 0 else None

    def worker() -> None:
        while (key := feed.get()) is not None:
            with computing(gate):
                row = run(key)
            done.put(row)

    return worker


def in_threads(run: Callable, todo: Iterable, k: int, stop=lambda: False, slots: int = 0) -> Iterator:
    """``run(key)`` for every key of ``todo``, at most ``k`` at once in daemon threads; yields the
    results as they finish. ``run`` must not raise (a runner's ``run_one`` records errors as rows).
    ``slots``: at most that many of them compute at once (:mod:`quarc.gate`; 0: no limit).

    On an interrupt the episodes in flight are abandoned (daemon threads end with the process; their
    rows are never yielded, so ``--resume`` reruns them)."""
    feed: queue.Queue = queue.Queue()
    done: queue.Queue = queue.Queue()

    worker = _worker(run, feed, done, k, slots)
    threads = [threading.Thread(target=worker, name=f"quarc-episode-{i}", daemon=True) for i in range(k)]
    for t in threads:
        t.start()
    try:
        yield from _feed(todo, k, stop, feed, done)
    finally:
        for _ in threads:
            feed.put(None)


def _process_main(run: Callable, k: int, feed, done, init, init_args, slots: int = 0) -> None:
    """A worker process: ``k`` threads that each take the next key and put back its row."""
    init(*init_args)
    worker = _worker(run, feed, done, k, slots)
    threads = [threading.Thread(target=worker, daemon=True) for _ in range(k)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()


def in_processes(run: Callable, todo: Iterable, workers: int, k: int, stop=lambda: False, init=None,
                 init_args=(), slots: int = 0) -> Iterator:
    """:func:`in_threads` in ``workers`` spawned processes of ``k`` threads each (``run`` and
    ``init`` are picklable module functions; ``init(*init_args)`` starts each process; ``slots``
    per process). A process that dies ends the run with a :class:`QuarcError`; the rows that came
    back are the caller's."""
    ctx = mp.get_context("spawn")
    feed, done = ctx.Queue(), ctx.Queue()
    procs = [ctx.Process(target=_process_main, args=(run, k, feed, done, init or _noop, init_args, slots), daemon=True)
             for _ in range(workers)]
    for p in procs:
        p.start()
    def check_alive() -> None:
        dead = [p for p in procs if not p.is_alive()]
        if dead:
            raise QuarcError(f"a worker process ended (exit code {dead[0].exitcode}) with episodes in "
                             "flight; they are not recorded: --resume runs them")

    ok = False
    try:
        yield from _feed(todo, workers * k, stop, feed, done, check_alive)
        ok = True
    finally:
        if ok:
            for _ in range(workers * k):
                feed.put(None)
            for p in procs:
                p.join(timeout=30)
        for p in procs:
            if p.is_alive():
                p.terminate()
        for p in procs:
            p.join(timeout=5)
        feed.close()
        done.close()


def _noop(*_a) -> None:
    pass
