"""Where a run's episodes run: every local path goes through the in-flight schedulers of
:mod:`quarc.eval.inflight` (threads of this process with one worker, threads of each of several
spawned processes with more; one worker with one episode in flight is the plain case of the
first), ``backend="ray"`` through a Ray cluster (:mod:`quarc.eval.ray_backend`).

At most ``workers x concurrency`` episodes are in flight, so that a stop acts at once and an
interrupt loses at most those; no new episode starts once ``stop()`` is true; the workers of a
run that is interrupted (Ctrl-C, SIGTERM) are ended.
"""

from __future__ import annotations

from quarc import gate
from quarc.errors import QuarcError
from quarc.eval import pool as world_pool
from quarc.eval.inflight import in_processes, in_threads
from quarc.eval.ray_backend import execute_ray
from quarc.eval.runconfig import EvalConfig, concurrency
from quarc.eval.worker import Worker, start_process, warm
from quarc.world.worlds import WORLDS


def execute(cfg: EvalConfig, todo, stop=lambda: False, selected=(), desk=None):
    """Yield the rows of the episodes ``todo`` (their keys) as they finish. ``selected``: the run's
    selected tasks (the episodes run in this process take them from there); ``desk``: where a
    person plays the planners that need one (those run in this process)."""
    if not todo:
        return
    if cfg.backend not in ("local", "ray"):
        raise QuarcError(f"unknown backend {cfg.backend!r} (local or ray)")
    k = concurrency(cfg)
    workers = max(1, cfg.workers)
    # $QUARC_WORLDS (or, unset, the memory worlds of their own would take): the worlds each worker's
    # episodes in flight share (a Ray worker has one core)
    cores = 1 if cfg.backend == "ray" else world_pool.worker_cores(workers)  # what each worker may use
    world_class = WORLDS.load(cfg.sim)
    # the pool's worlds in simulator processes (as the world class prefers, or $QUARC_POOL): only
    # where the run is one process (a worker process or a Ray worker keeps its pool's worlds in
    # its own threads: it is one of several processes already)
    processes = world_pool.worlds_in_processes(world_class) and workers == 1 and cfg.backend == "local"
    worlds = world_pool.process_size(workers, k > 1, cores=cores, in_flight=workers * k,
                                     world_mb=getattr(world_class, "world_mb", 0.0), processes=processes)
    # $QUARC_SLOTS (auto: a core each): the episodes of a worker that compute at once
    slots = gate.slots(cores)
    if worlds:
        todo = by_scene(cfg, todo, selected)
    if cfg.backend == "ray":  # several episodes in flight per Ray worker
        yield from execute_ray(cfg, todo, stop, worlds, slots)
        return
    if workers == 1:
        if k > 1:
            warm(cfg)
        worker = Worker(cfg, selected, desk, worlds=worlds, processes=processes)
        try:
            yield from in_threads(worker, todo, k, stop, slots)
        finally:
            worker.close()
        return
    yield from in_processes(Worker(cfg, worlds=worlds), todo, workers, k, stop, init=start_process,
                            init_args=(workers, cfg, k > 1), slots=slots)


def by_scene(cfg: EvalConfig, todo, selected):
    """``todo`` with the episodes of one scene together (:func:`quarc.eval.pool.by_scene`), so that
    those in flight at once share the pool's worlds; the scene of a key is its selected task's."""
    tasks = {t.id: t for t in selected}
    scenes: dict = {}

    def scene(key):
        if key.task not in scenes:
            t = tasks.get(key.task)
            scenes[key.task] = world_pool.scene_key(cfg.sim, t, {"physics": cfg.physics}) if t is not None else key.task
        return scenes[key.task]

    return world_pool.by_scene(todo, scene) if tasks else todo
