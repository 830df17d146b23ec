"""``--backend ray``: episodes on a Ray cluster, several in flight in each Ray worker.

Each of ``workers`` Ray workers is an actor (one CPU) that runs up to ``per_worker`` episodes at
once in threads (a threaded actor, ``max_concurrency``), as :func:`quarc.eval.inflight.in_threads`
does in one process: an episode that waits on a model server holds no core, so a worker holds
several. The driver keeps each actor at most ``per_worker`` episodes, and yields each row as it
comes back; only the driver's caller records rows (``results.jsonl``).

When a node (or an actor's process) is lost, its episodes in flight come back as errors of the
actor: they are not recorded, and go back to the queue for the actors that are left (and for
one started in the lost one's place, once the cluster can hold it). A row is yielded once per
episode, whatever happens: no episode lost, none counted twice. When no actor is left and none
can be started within :data:`NO_WORKER_TIMEOUT_S`, the run ends with a :class:`QuarcError` that
says ``--resume`` (which reruns exactly the episodes without a row).
"""

from __future__ import annotations

import os
import time
from collections import deque
from collections.abc import Callable, Iterable, Iterator

from quarc.errors import QuarcError
from quarc.gate import Gate, computing

#: Seconds the driver waits for a new Ray worker when every one it had was lost.
NO_WORKER_TIMEOUT_S = 120.0
#: Seconds between the driver's looks at its stop condition while episodes are in flight.
_POLL_S = 0.5


class _EpisodeWorker:
    """A Ray actor's body: ``init(*init_args)`` once, then ``run(key)`` from up to
    ``max_concurrency`` threads at once."""

    def __init__(self, run: Callable, init: Callable | None, init_args: tuple, slots: int = 0):
        if init is not None:
            init(*init_args)
        self._run = run
        self._gate = Gate(slots) if slots > 0 else None  # its threads share its core (quarc.gate)

    def ready(self) -> bool:
        return True

    def run(self, key):
        with computing(self._gate):
            return self._run(key)


def _ray():
    try:
        import ray  # heavy, and only for --backend ray
    except ImportError as e:
        raise QuarcError("--backend ray needs the 'ray' package (pip install 'quarc[eval]')") from e
    return ray


def in_ray_actors(run: Callable, todo: Iterable, workers: int, per_worker: int, stop=lambda: False,
                  init: Callable | None = None, init_args: tuple = (), address: str | None = None,
                  env: dict | None = None, log=lambda m: None, slots: int = 0) -> Iterator:
    """``run(key)`` for every key of ``todo`` on ``workers`` Ray actors of ``per_worker`` threads
    each, at most ``slots`` of them computing at once (:mod:`quarc.gate`; 0: no limit); yields the
    results as they finish (``run`` must not raise: a runner's ``run_one`` records errors as rows).
    No new key starts once ``stop()`` is true. Starts a local Ray instance unless one is running or
    ``address`` names a cluster."""
    ray = _ray()
    from ray.exceptions import ActorDiedError, ActorUnavailableError, RayActorError  # with ray itself, only for --backend ray

    lost_errors = (RayActorError, ActorDiedError, ActorUnavailableError)
    started = False
    if not ray.is_initialized():
        if address:
            ray.init(address=address, log_to_driver=False)
        else:
            ray.init(num_cpus=max(1, workers), include_dashboard=False, log_to_driver=False,
                     runtime_env={"env_vars": dict(env or {})})
        started = True
    per_worker = max(1, int(per_worker))
    cls = ray.remote(num_cpus=1, max_concurrency=per_worker, max_restarts=0)(_EpisodeWorker)
    queue = deque(todo)
    done: set = set()  # the keys whose row was yielded
    live: dict = {}  # actor -> its calls in flight {ref: key}
    starting: dict = {}  # ready() ref -> actor not yet known to run
    calls: dict = {}  # ref -> (actor, key)
    lost_since = None
    failed_starts = 0  # workers in a row that died before they could run anything

    def start(n: int) -> None:
        for _ in range(n):
            a = cls.remote(run, init, init_args, slots if per_worker > 1 else 0)
            starting[a.ready.remote()] = a

    def lose(actor, why: str) -> None:
        nonlocal lost_since
        for ref, key in live.pop(actor, {}).items():
            calls.pop(ref, None)
            if key not in done:
                queue.appendleft(key)  # run again elsewhere; it has no row
        log(f"ray: a worker was lost ({why}); its episodes in flight run again")
        _kill(ray, actor)
        start(1)  # in its place, once the cluster can hold it
        if not live:
            lost_since = time.monotonic()

    start(max(1, workers))
    try:
        while queue or calls:
            for a, flying in live.items():  # fill every known actor up to per_worker
                while queue and len(flying) < per_worker and not stop():
                    key = queue.popleft()
                    ref = a.run.remote(key)
                    flying[ref] = key
                    calls[ref] = (a, key)
            if not calls and (stop() or not queue):
                break
            waiting = list(calls) + list(starting)
            if not waiting:
                raise QuarcError("ray: no worker left to run the episodes; --resume runs the rest")
            ready, _ = ray.wait(waiting, num_returns=1, timeout=_POLL_S)
            for ref in ready:
                if ref in starting:
                    a = starting.pop(ref)
                    try:
                        ray.get(ref)
                    except lost_errors as e:  # lost, or its start failed, before it ran anything
                        failed_starts += 1
                        if failed_starts > max(2, workers):
                            first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
                            raise QuarcError(f"ray: {failed_starts} workers in a row could not start (the last: "
                                             f"{first[:300]}); {len(queue)} episode(s) not run: --resume runs them "
                                             "once the cluster works") from None
                        if not live and not starting:
                            start(1)
                        continue
                    live[a] = {}
                    lost_since, failed_starts = None, 0
                    continue
                if ref not in calls:  # a call of an actor lost just before, in the same batch: queued again
                    continue
                a, key = calls.pop(ref)
                try:
                    row = ray.get(ref)
                except lost_errors as e:
                    calls[ref] = (a, key)  # lose() takes it back to the queue with the actor's others
                    lose(a, type(e).__name__)
                    continue
                live[a].pop(ref, None)
                if key in done:  # never twice (a call Ray retried behind our back)
                    continue
                done.add(key)
                yield row
            if not live and lost_since is not None and time.monotonic() - lost_since > NO_WORKER_TIMEOUT_S:
                raise QuarcError(f"ray: every worker was lost and none could start again within "
                                 f"{NO_WORKER_TIMEOUT_S:g} s; {len(queue)} episode(s) not run: --resume runs them")
    finally:
        for a in list(live) + list(starting.values()):
            _kill(ray, a)
        if started:
            ray.shutdown()


def _kill(ray, actor) -> None:
    try:
        ray.kill(actor, no_restart=True)
    except Exception:  # noqa: BLE001 - an actor already gone (its node with it)
        pass


def _actor_start(cfg, threaded: bool) -> None:
    """A Ray worker of the run: with several episodes in flight, the run's world, planners and
    model backend are imported before the threads start (:func:`quarc.eval.worker.warm`)."""
    if threaded:
        from quarc.eval.worker import warm  # (the executor calls this module: imported when it runs)

        warm(cfg)


def execute_ray(cfg, todo, stop=lambda: False, worlds: int = 0, slots: int = 0) -> Iterator:
    """The run's ``--backend ray``: every episode of ``todo`` on ``cfg.workers`` Ray workers
    with ``concurrency(cfg)`` in flight each (:func:`in_ray_actors`), ``slots`` of them computing
    at once; each worker is the run's :class:`~quarc.eval.worker.Worker` with a pool of ``worlds``
    worlds (it pickles as its configuration and that size)."""
    from quarc.eval.runconfig import concurrency  # (the executor calls this module: imported when it runs)
    from quarc.eval.worker import Worker  # (likewise)

    k = concurrency(cfg)
    yield from in_ray_actors(Worker(cfg, worlds=worlds), todo, max(1, cfg.workers), k, stop,
                             init=_actor_start, init_args=(cfg, k > 1), address=cfg.ray_address,
                             env={"MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}, slots=slots)
