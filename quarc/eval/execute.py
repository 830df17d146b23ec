"""Where a run's episodes run: every local path goes through the in-flight schedulers of
:mod:`quarc.eval.inflight` (threads of this process with one worker, threads of each of several
spawned processes with more; one worker with one episode in flight is the plain case of the
first), ``backend="ray"`` through a Ray cluster (:mod:`quarc.eval.ray_backend`).

At most ``workers x concurrency`` episodes are in flight, so that a stop acts at once and an
interrupt loses at most those; no new episode starts once ``stop()`` is true; the workers of a
run that is interrupted (Ctrl-C, SIGTERM) are ended.
"""

from __future__ import annotations

from quarc.errors import QuarcError
from quarc.eval import pool as world_pool
from quarc.eval.inflight import in_processes, in_threads
from quarc.eval.ray_backend import execute_ray
from quarc.eval.runconfig import EvalConfig, concurrency
from quarc.eval.worker import Worker, start_process, warm


def execute(cfg: EvalConfig, todo, stop=lambda: False, selected=(), desk=None):
    """Yield the rows of the episodes ``todo`` (their keys) as they finish. ``selected``: the run's
    selected tasks (the episodes run in this process take them from there); ``desk``: where a
    person plays the planners that need one (those run in this process)."""
    if not todo:
        return
    if cfg.backend == "ray":  # several episodes in flight per Ray worker
        yield from execute_ray(cfg, todo, stop)
        return
    if cfg.backend != "local":
        raise QuarcError(f"unknown backend {cfg.backend!r} (local or ray)")
    k = concurrency(cfg)
    if cfg.workers <= 1:
        if k > 1:
            warm(cfg)
        with world_pool.serving(world_pool.process_size(1, k > 1)):  # $QUARC_WORLDS: worlds shared in flight
            yield from in_threads(Worker(cfg, selected, desk), todo, k, stop)
        return
    yield from in_processes(Worker(cfg), todo, cfg.workers, k, stop, init=start_process,
                            init_args=(cfg.workers, cfg, k > 1))
