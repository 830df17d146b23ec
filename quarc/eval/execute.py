"""Where a run's episodes run: every local path goes through the in-flight schedulers of
:mod:`quarc.eval.inflight` (threads of this process with one worker, threads of each of several
spawned processes with more; one worker with one episode in flight is the plain case of the
first), ``backend="ray"`` through a Ray cluster.

At most ``workers x concurrency`` episodes are in flight, so that a stop acts at once and an
interrupt loses at most those; no new episode starts once ``stop()`` is true; the workers of a
run that is interrupted (Ctrl-C, SIGTERM) are ended.
"""

from __future__ import annotations

import os

from quarc.errors import QuarcError
from quarc.eval.inflight import in_processes, in_threads
from quarc.eval.runconfig import EvalConfig, concurrency
from quarc.eval.worker import Worker, run_in_process, start_process, warm


def execute(cfg: EvalConfig, todo, stop=lambda: False, selected=(), desk=None):
    """Yield the rows of the episodes ``todo`` (their keys) as they finish. ``selected``: the run's
    selected tasks (the episodes run in this process take them from there); ``desk``: where a
    person plays the planners that need one (those run in this process)."""
    if not todo:
        return
    if cfg.backend == "ray":
        yield from _execute_ray(cfg, todo, stop)
        return
    if cfg.backend != "local":
        raise QuarcError(f"unknown backend {cfg.backend!r} (local or ray)")
    k = concurrency(cfg)
    if cfg.workers <= 1:
        if k > 1:
            warm(cfg)
        yield from in_threads(Worker(cfg, selected, desk), todo, k, stop)
        return
    yield from in_processes(Worker(cfg), todo, cfg.workers, k, stop, init=start_process,
                            init_args=(cfg.workers, cfg, k > 1))


def _execute_ray(cfg: EvalConfig, todo, stop=lambda: False):
    try:
        import ray  # heavy, and only for --backend ray
    except ImportError as e:
        raise QuarcError("--backend ray needs the 'ray' package (pip install 'quarc[eval]')") from e
    started = False
    if not ray.is_initialized():
        if cfg.ray_address:
            ray.init(address=cfg.ray_address, log_to_driver=False)
        else:
            ray.init(num_cpus=max(1, cfg.workers), include_dashboard=False, log_to_driver=False,
                     runtime_env={"env_vars": {"MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}})
        started = True
    try:
        remote = ray.remote(num_cpus=1)(run_in_process)
        queue = list(todo)
        refs: list = []
        window = max(1, cfg.workers) * 2
        while queue or refs:
            while queue and len(refs) < window and not stop():
                refs.append(remote.remote(cfg, queue.pop(0)))
            if not refs:
                break
            ready, refs = ray.wait(refs, num_returns=1)
            for r in ready:
                yield ray.get(r)
    finally:
        if started:
            ray.shutdown()
