"""``--backend ray`` with several episodes in flight per Ray worker (:mod:`quarc.eval.ray_backend`)
on a local Ray instance: the episodes of a worker overlap, and a worker whose process dies in
the middle loses no episode and counts none twice. (The two-node cluster whose node is killed:
``tests/test_ray_cluster.py``.)"""

import os
import sys
import threading
import time

import pytest

ray = pytest.importorskip("ray")
from ray import cloudpickle  # noqa: E402 - Ray's own

from quarc.eval.ray_backend import in_ray_actors  # noqa: E402


cloudpickle.register_pickle_by_value(sys.modules[__name__])  # the workers cannot import this test module

_STATE: dict = {}  # in the worker: its lock, made there (a lock is not pickled)
_NOW = [0, 0]  # in flight in this process, the most at once


def _slow(key, marker=None):
    """An episode of 0.4 s that says its process and how many ran at once in it; with ``marker``,
    key 3's first run ends its whole process (a lost node, as far as its episodes know)."""
    if marker is not None and key == 3 and not os.path.exists(marker):
        open(marker, "w").close()
        time.sleep(0.2)
        os._exit(1)
    lock = _STATE.setdefault("lock", threading.Lock())  # atomic: one lock per process
    with lock:
        _NOW[0] += 1
        _NOW[1] = max(_NOW[1], _NOW[0])
    time.sleep(0.4)
    with lock:
        _NOW[0] -= 1
        return {"key": key, "pid": os.getpid(), "peak": _NOW[1]}


@pytest.fixture(scope="module")
def local_ray():
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield
    ray.shutdown()


@pytest.mark.slow  # a Ray instance takes seconds to start
def test_each_ray_worker_runs_several_episodes_at_once(local_ray):
    rows = list(in_ray_actors(_slow, range(12), workers=2, per_worker=3))
    assert sorted(r["key"] for r in rows) == list(range(12))
    pids = {r["pid"] for r in rows}
    assert len(pids) == 2  # two workers...
    assert all(max(r["peak"] for r in rows if r["pid"] == p) == 3 for p in pids)  # ...of three in flight each


@pytest.mark.slow  # a Ray instance takes seconds to start
def test_a_lost_worker_loses_no_episode_and_counts_none_twice(local_ray, tmp_path):
    from functools import partial

    lost = []
    rows = list(in_ray_actors(partial(_slow, marker=str(tmp_path / "died")), range(12), workers=2, per_worker=3,
                              log=lost.append))
    assert (tmp_path / "died").exists() and lost and "lost" in lost[0]  # a worker did die, with episodes in flight
    keys = [r["key"] for r in rows]
    assert sorted(keys) == list(range(12))  # every episode once


def _fails_to_start():
    raise RuntimeError("no world here")


@pytest.mark.slow  # a Ray instance takes seconds to start
def test_workers_that_cannot_start_end_the_run_in_one_line(local_ray):
    from quarc.errors import QuarcError

    with pytest.raises(QuarcError, match="could not start.*--resume"):
        list(in_ray_actors(_slow, range(4), workers=2, per_worker=2, init=_fails_to_start))


@pytest.mark.slow  # a Ray instance takes seconds to start
def test_no_new_episode_starts_once_stopped(local_ray):
    got = []
    for r in in_ray_actors(_slow, range(20), workers=2, per_worker=2, stop=lambda: len(got) >= 1):
        got.append(r)
    assert 1 <= len(got) <= 4  # the first back, and those already in flight


# --- the driver's bookkeeping against a stand-in for Ray (no cluster: runs in the default selection) --------
class _Died(Exception):
    pass


class _FakeRay:
    """The part of Ray the driver uses: actors of ``max_concurrency`` threads, refs as futures,
    ``wait``/``get``/``kill``; an actor whose call raises :class:`NodeLost` dies with every call
    it has in flight (as when its node goes away)."""

    class NodeLost(Exception):
        pass

    def __init__(self):
        import types
        from concurrent.futures import ThreadPoolExecutor

        self.exceptions = types.SimpleNamespace(RayActorError=_Died, ActorDiedError=_Died, ActorUnavailableError=_Died)
        self._pool = ThreadPoolExecutor
        self.actors = []

    def is_initialized(self):
        return True

    def remote(self, **opts):
        fake = self

        def wrap(cls):
            class Handle:
                def __init__(self, *args):
                    self.obj, self.lock, self.pending, self.dead = None, threading.Lock(), set(), False
                    self.now = self.peak = self.ran = 0
                    self.pool = fake._pool(max_workers=opts["max_concurrency"])
                    self.obj = cls(*args)
                    fake.actors.append(self)
                    self.ready = _Method(self, lambda: True)
                    self.run = _Method(self, lambda key: self._run(key))

                def _run(self, key):
                    with self.lock:
                        self.now += 1
                        self.peak = max(self.peak, self.now)
                    try:
                        return self.obj.run(key)
                    finally:
                        with self.lock:
                            self.now -= 1
                            self.ran += 1

                def die(self):
                    with self.lock:
                        self.dead = True
                        pending, self.pending = list(self.pending), set()
                    for f in pending:
                        if not f.done():
                            f.set_exception(_Died("the actor died"))

            class Cls:
                @staticmethod
                def remote(*args):
                    return Handle(*args)

            return Cls

        return wrap

    def wait(self, refs, num_returns=1, timeout=None):
        from concurrent.futures import FIRST_COMPLETED
        from concurrent.futures import wait as fwait

        done, _ = fwait(refs, timeout=timeout, return_when=FIRST_COMPLETED)
        ready = [r for r in refs if r in done]
        return ready, [r for r in refs if r not in done]

    def get(self, ref):
        return ref.result()

    def kill(self, actor, no_restart=True):
        actor.die()


class _Method:
    def __init__(self, handle, fn):
        self.handle, self.fn = handle, fn

    def remote(self, *args):
        from concurrent.futures import Future

        h, out = self.handle, Future()
        if h.dead:
            out.set_exception(_Died("the actor is dead"))
            return out
        with h.lock:
            h.pending.add(out)

        def call():
            try:
                res = self.fn(*args)
            except _FakeRay.NodeLost:
                h.die()
                return
            except BaseException as e:  # noqa: BLE001
                res, exc = None, e
            else:
                exc = None
            with h.lock:
                if out not in h.pending:  # died meanwhile: its answer is never seen
                    return
                h.pending.discard(out)
            out.set_exception(exc) if exc else out.set_result(res)

        h.pool.submit(call)
        return out


@pytest.fixture
def fake_ray(monkeypatch):
    fake = _FakeRay()
    monkeypatch.setitem(sys.modules, "ray", fake)
    monkeypatch.setitem(sys.modules, "ray.exceptions", fake.exceptions)
    return fake


def _episode(key, lose_on=None, seen=None):
    if seen is not None:
        seen.append(key)
        if key == lose_on and seen.count(key) == 1:
            time.sleep(0.05)
            raise _FakeRay.NodeLost()
    time.sleep(0.1)
    return {"key": key}


def test_the_driver_keeps_several_in_flight_on_each_worker(fake_ray):
    from functools import partial

    rows = list(in_ray_actors(partial(_episode), range(12), workers=2, per_worker=3))
    assert sorted(r["key"] for r in rows) == list(range(12))
    assert len(fake_ray.actors) == 2 and [a.peak for a in fake_ray.actors] == [3, 3]


def test_the_driver_reruns_a_lost_workers_episodes_once(fake_ray):
    from functools import partial

    seen, said = [], []
    rows = list(in_ray_actors(partial(_episode, lose_on=4, seen=seen), range(12), workers=2, per_worker=3,
                              log=said.append))
    keys = sorted(r["key"] for r in rows)
    assert keys == list(range(12))  # every episode once, although a worker died with three in flight
    assert seen.count(4) == 2 and "lost" in said[0]
    assert len(said) == 1 and len(fake_ray.actors) == 3  # one lost, one started in its place
    assert 13 <= len(seen) <= 15  # the lost worker's (up to three) in flight ran again, nothing else
