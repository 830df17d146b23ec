"""A worker's set-up: what the episodes of one worker (a process, or the parent itself) share.

A :class:`Worker` holds the run's configuration and makes, once for all the episodes it runs (in
its threads: :mod:`quarc.eval.inflight`), the model, the tasks of each seed and their variants;
calling it runs one episode (:func:`quarc.eval.episode_run.run_one`). With several episodes in
flight it may hold a pool of worlds they share (``worlds``, :mod:`quarc.eval.pool`). It pickles as
its configuration and pool size alone: a process it is sent to makes its own model, tasks and
pool. :func:`start_process` starts a worker process of the local pool; :func:`warm` imports what
threads would otherwise import at once.
"""

from __future__ import annotations

import json
import os
import signal
import threading

from quarc.errors import QuarcError
from quarc.eval import pool as world_pool
from quarc.eval.episode_run import run_one
from quarc.eval.runconfig import EvalConfig
from quarc.models.local import THREADS_ENV
from quarc.models.registry import BACKENDS, backend_name, create_cached, default_constrain
from quarc.planners.registry import create_for_run as create_planner
from quarc.planners.registry import factory, needs_model, needs_person
from quarc.suites import load_tasks
from quarc.suites.variants import expand
from quarc.tasks.variants import SEP, base_id
from quarc.world.worlds import WORLDS


def planner_settings(cfg: EvalConfig) -> dict:
    """The run's settings a planner may take (each planner class says which in ``run_settings``)."""
    constrain = cfg.constrain if cfg.constrain is not None else default_constrain(cfg.model)
    return {"temperature": cfg.temperature, "max_tokens": cfg.max_tokens, "constrain": constrain,
            "knowledge": cfg.knowledge,
            "max_replans": cfg.max_replans, "samples": cfg.samples}


class Worker:
    """The episodes of one worker of the run ``cfg``. ``selected``: the run's selected tasks when
    the worker is the parent itself (their variants are taken from them instead of made again).
    ``desk``: where a person plays the planners that need one (the serving app's; in-process only).
    ``worlds``: the size of the pool of worlds its episodes share (:mod:`quarc.eval.pool`, made
    when the first episode asks for a world; 0: a world per episode), its worlds in simulator
    processes of their own with ``processes``; :meth:`close` ends it."""

    def __init__(self, cfg: EvalConfig, selected=(), desk=None, worlds: int = 0, processes: bool = False):
        self.cfg = cfg
        self.desk = desk
        self.worlds = worlds
        self.processes = processes
        self._pool: world_pool.WorldPool | None = None
        self._made: dict = {}
        self._lock = threading.Lock()  # the episodes of the worker's threads share its model and tasks
        if cfg.paraphrases or cfg.jitter:
            for t in selected:  # (variants exist for the built-in suites only, which no seed changes)
                for s in cfg.seeds:
                    self._made.setdefault(("variants", s, t.variant_of), {})[t.id] = t

    def __getstate__(self) -> dict:  # (a worker process keeps its pool's worlds in its threads)
        return {"cfg": self.cfg, "worlds": self.worlds}

    def __setstate__(self, state: dict) -> None:
        self.__init__(state["cfg"], worlds=state["worlds"])

    def __call__(self, key) -> dict:
        """The row of the episode ``key`` (``(planner, task, seed)``), its trace written."""
        return run_one(self, key, self.desk)

    def _once(self, key: tuple, make):
        """What ``make()`` makes, made the first time (once, whichever thread asks first)."""
        with self._lock:
            if key not in self._made:
                self._made[key] = make()
            return self._made[key]

    def world(self, task):
        """The world of an episode of ``task``: one of the worker's pool (when it has one and the
        world class can be pooled), else one of its own; closed by the episode."""
        cfg = self.cfg
        with self._lock:
            if self._pool is None and self.worlds > 0:
                self._pool = world_pool.WorldPool(self.worlds, processes=self.processes)
            pool = self._pool
        return world_pool.make_world(pool, cfg.sim, task, {"physics": cfg.physics}, video=cfg.video)

    def close(self) -> None:
        """End the worker's pool of worlds, if it made one (each pooled world is closed)."""
        with self._lock:
            pool, self._pool = self._pool, None
        if pool is not None:
            pool.close()

    def model(self):
        """The run's model (its rate limits shared out between the run's worker processes)."""
        cfg = self.cfg
        opts = {k: v for k, v in (cfg.model_options or {}).items() if v is not None}
        for k in ("rpm", "tpm"):  # the run's budget, shared out between its processes (each has one limiter)
            if opts.get(k) and cfg.workers > 1:
                opts[k] = max(1, opts[k] // cfg.workers)
        return self._once(("model", json.dumps(opts, sort_keys=True, default=str)),
                          lambda: create_cached(cfg.model, cache=cfg.cache, cache_path=cfg.cache_path,
                                                base_url=cfg.base_url, **opts))

    def planner(self, name: str, desk=None):
        """A new planner ``name`` with the run's settings, and the model it talks to (None: model-free).
        ``desk``: where a person plays a planner that needs one (the serving app's)."""
        model = self.model() if needs_model(name) else None
        person = {"desk": desk} if desk is not None and needs_person(name) else {}
        return create_planner(name, planner_settings(self.cfg), model, **person), model

    def _tasks(self, seed: int):
        return self._once(("tasks", seed), lambda: load_tasks(self.cfg.tasks, seed=seed))

    def task(self, seed: int, task_id: str):
        """The task an episode runs: from the source, or a variant made again from it (the same for
        the same run: variants are seeded)."""
        cfg = self.cfg
        if not (cfg.paraphrases or cfg.jitter) or SEP not in task_id:
            return self._tasks(seed).get(task_id)
        base = self._tasks(seed).get(base_id(task_id))
        variants = self._once(("variants", seed, base_id(task_id)),
                              lambda: {t.id: t for t in expand(base, cfg.paraphrases, cfg.jitter, cfg.variant_seed)})
        try:
            return variants[task_id]
        except KeyError:
            raise QuarcError(f"{task_id} is no variant of this run") from None


def share_cpus(workers: int) -> None:
    """An embedded model in a worker process gets its share of the CPUs (``$QUARC_THREADS``, unless
    set), so that the workers' llama.cpp threads do not outnumber the cores."""
    if not os.environ.get(THREADS_ENV):
        os.environ[THREADS_ENV] = str(world_pool.worker_cores(workers))


def warm(cfg: EvalConfig) -> None:
    """Import the run's world, planners and model backend in this thread before episodes start in
    threads (a module imported by several threads at once may be seen half made)."""
    WORLDS.load(cfg.sim)
    for p in cfg.planners:
        factory(p)
    if any(needs_model(p) for p in cfg.planners):
        opts = {"base_url": cfg.base_url} if cfg.base_url else {}
        BACKENDS.load(backend_name(cfg.model, **opts))


def start_process(workers: int, cfg: EvalConfig, threaded: bool) -> None:
    """The start of a worker process of the local pool (:func:`quarc.eval.inflight.in_processes`):
    Ctrl-C is the parent's to handle (it ends the workers and keeps what finished), not a traceback
    from every worker; its share of the CPUs; with several episodes in flight, :func:`warm`."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    share_cpus(workers)
    if threaded:
        warm(cfg)
