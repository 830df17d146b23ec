"""A pool of worlds per worker: the episodes in flight share a few simulators.

An episode that waits on a model needs no simulator. A worker with a pool
(:class:`quarc.eval.worker.Worker`; its size: ``$QUARC_WORLDS``, or :func:`pool_size`'s rule)
gives each episode a :class:`PooledWorld` instead of a world of its own (:func:`make_world`):
every call on it (reset, check, execute, render) runs on one of the pool's threads, in a world
built there for the episode's scene (:func:`scene_key`: the task's bowls, not its instruction)
and settings. Between two calls the episode keeps only its saved state
(``World.save_state()``, a few hundred kB for MuJoCo) while the world serves others; before its
next call a world of the same scene is restored from it (``restore_state``), or the world it left
is still as it left it and goes on. A world is saved when another episode takes it, so an episode
whose world nobody wanted in between pays nothing.

Each world lives and dies on its thread (MuJoCo's GL context and the thread's reach engine stay
with it), or, with ``processes`` (``$QUARC_POOL``, by default as the world class prefers: its
``pool_processes``), in a simulator process of its thread's own (:class:`_Remote`, started when
first asked): the thread then sends the episode's call, saved state and fault plan through a socket
and gets back the result, the world's state and the plan as the call left it, so that the
skills' Python runs beside the episodes' instead of under one GIL. A job goes to the thread that
holds the episode's world, else to a free thread holding a world of the same scene (a restore:
milliseconds), else to any free thread (a world is built: ~0.1-0.2 s in MuJoCo ``fast``). A
world class that does not declare ``saves_state`` is never pooled: each episode builds its own,
as without a pool. A simulator process that ends with a world in it (killed, out of memory) is
an error of the episode whose state it held (:class:`SimulatorEnded`); the next call starts a
new process.

The trajectory is that of a world never left, bit for bit (``tests/test_pool.py``): the episode's
fault plan is given back to the world at every call (its draws stay the episode's).
"""

from __future__ import annotations

import collections
import ctypes
import dataclasses
import hashlib
import itertools
import json
import os
import pickle
import signal
import socket
import subprocess
import sys
import threading
import time
import traceback
from collections.abc import Callable, Mapping
from multiprocessing.connection import Connection
from typing import Any

from quarc import gate
from quarc.errors import QuarcError
from quarc.gate import count_setting
from quarc.models.local import cpu_count
from quarc.strict import did_you_mean
from quarc.world.worlds import WORLDS
from quarc.world.worlds import create_for_run as create_world

#: Seconds a thread keeps its world for the episode it just served while others wait, when its
#: last switch to another episode took longer: the episode's next call (check, then execute,
#: then render) usually comes within microseconds.
HOLD_S = 0.02


def _trim() -> None:
    """Give the C heap's free memory back to the system (glibc): a world closed and another
    built leave its pages fragmented (~7 MB per MuJoCo world and frame at 960x540 otherwise)."""
    if _LIBC is not None:
        _LIBC.malloc_trim(0)


try:
    _LIBC = ctypes.CDLL("libc.so.6") if sys.platform.startswith("linux") else None
    _LIBC.malloc_trim  # noqa: B018 - glibc's
except (OSError, AttributeError):
    _LIBC = None


def pooled(world_class) -> bool:
    """Whether worlds of ``world_class`` can be pooled (they declare ``saves_state``)."""
    return bool(getattr(world_class, "saves_state", False))


@dataclasses.dataclass(frozen=True)
class _Make:
    """What builds an episode's world (picklable: a simulator process builds it from this)."""

    kind: str
    task: Any
    settings: Mapping[str, Any]

    def __call__(self):
        return create_world(self.kind, self.task, self.settings)


class _Host:
    """The world of one of the pool's slots, where it lives: on the slot's thread, or in the
    slot's simulator process (:func:`simulate`). It is built for a scene (``key``) and holds the
    state of one episode at a time (``holds``, the episode's token)."""

    def __init__(self):
        self.key = None
        self.world = None
        self.initial = None  # the saved state of the world as built (a new episode starts from it)
        self.holds = None

    def save(self):
        """The saved state of the episode the world holds (another episode takes the world)."""
        try:
            return self.world.save_state()
        except BaseException:  # (that episode cannot go on: the pool says so; the world is not trusted again)
            self.discard()
            raise

    def serve(self, token: int, key, make, saved, faults, op, args):
        """``op`` of the world in the state of the episode ``token``: a world built for its scene
        ``key`` (by ``make``, when this one is not) and restored from its ``saved`` state (None:
        as built), unless it holds that episode's state already; ``faults``, the episode's plan,
        given to the world first. ``op``: a world method's name (called with ``args``),
        ``"layout"``, or a function of the world (threads only). Returns the result, the world's
        state, the plan as the call left it, what was done (built, restored, kept) and how long
        switching to the episode took (None: no switch)."""
        try:
            t0 = time.perf_counter()
            world = self.world
            if self.key != key or world is None:
                if make is None:
                    raise RuntimeError("a pooled world was asked to serve a scene it was not built for")
                if world is not None:
                    self.world = None
                    world.close()
                    del world  # freed here: a world's parts hold no reference cycle (tests/test_world_freed.py)
                    _trim()
                self.key = self.initial = self.holds = None
                world = self.world = make()
                self.key = key
                self.initial = world.save_state()
                done = ("built",)
                if saved is not None:
                    world.restore_state(saved)
                    done += ("restored",)
            elif self.holds != token:
                world.restore_state(saved if saved is not None else self.initial)
                done = ("restored",)
            else:
                done = ("kept",)
            switch = time.perf_counter() - t0 if self.holds != token else None
            self.holds = token
            world.faults = faults
            if callable(op):
                result = op(world)
            elif op == "layout":
                result = world.layout
            else:
                result = getattr(world, op)(*args)
            return result, world.state, faults, done, switch
        except BaseException:  # the episode's error; this world is not trusted again
            self.discard()
            raise

    def discard(self) -> None:
        w, self.world, self.key, self.holds = self.world, None, None, None
        if w is not None:
            try:
                w.close()
            except Exception:  # noqa: BLE001
                pass

    close = discard


class SimulatorEnded(QuarcError):
    """A pool's simulator process ended (killed, out of memory, crashed) with a world in it."""


def _portable(e: BaseException) -> BaseException:
    """``e`` as it can travel to the parent: itself (with its traceback in this process as a
    note) when it pickles, else a :class:`QuarcError` that says what it was."""
    note = "in the simulator process:\n" + traceback.format_exc()
    try:
        e.add_note(note)
        pickle.loads(pickle.dumps(e))
        return e
    except Exception:  # noqa: BLE001 - an exception that does not pickle
        out = QuarcError(f"{type(e).__name__}: {e}")
        out.add_note(note)
        return out


def simulate(conn) -> None:
    """A simulator process of a pool (:class:`_Remote`, :mod:`quarc.eval.simulator`): a
    :class:`_Host` serving the requests of its slot's thread through ``conn`` until told to stop
    (None) or until the parent goes (its socket closes)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's: it closes the pool
    host = _Host()
    try:
        while True:
            try:
                msg = conn.recv()
            except (EOFError, OSError):
                return
            if msg is None:
                return
            what, args = msg
            try:
                reply = ("ok", host.save() if what == "save" else host.serve(*args))
            except BaseException as e:  # noqa: BLE001 - the episode's, sent back
                reply = ("error", _portable(e))
            try:
                conn.send(reply)
            except (EOFError, OSError):
                return
            except Exception as e:  # noqa: BLE001 - a result that does not pickle
                host.discard()
                conn.send(("error", _portable(e)))
    finally:
        host.close()


class _Remote:
    """A :class:`_Host` in a simulator process of its own (``python -m quarc.eval.simulator``,
    started when first asked), driven by its slot's thread: the same calls, their arguments and
    results pickled through a socket pair. The process is a fresh interpreter, not a spawn of
    this one: it imports none of the caller's ``__main__`` (a script without a main guard works),
    and it runs in a process group of its own, so that the terminal's Ctrl-C is the parent's to
    handle (the parent ends it; a parent that dies closes the socket, and it ends)."""

    def __init__(self, index: int):
        self.index = index
        self._proc = None
        self._conn = None

    def _start(self) -> None:
        mine, theirs = socket.socketpair()
        root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))  # (this quarc's)
        env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in (root, os.environ.get("PYTHONPATH")) if p))
        try:
            self._proc = subprocess.Popen([sys.executable, "-m", "quarc.eval.simulator", str(theirs.fileno())],
                                          pass_fds=(theirs.fileno(),), stdin=subprocess.DEVNULL, env=env,
                                          process_group=0)
        except BaseException:
            mine.close()
            raise
        finally:
            theirs.close()
        self._conn = Connection(mine.detach())

    def _call(self, what: str, args):
        if self._proc is None:
            self._start()
        try:
            self._conn.send((what, args))
            status, out = self._conn.recv()
        except (EOFError, OSError):
            code = self._end(5)
            raise SimulatorEnded(f"the simulator process of pooled world {self.index} ended (exit code {code}) "
                                 "with an episode's world in it") from None
        if status == "error":
            raise out
        return out

    def save(self):
        return self._call("save", None)

    def serve(self, *args):
        return self._call("serve", args)

    @property
    def pid(self) -> int | None:
        return self._proc.pid if self._proc is not None else None

    def _end(self, timeout: float):
        proc, conn, self._proc, self._conn = self._proc, self._conn, None, None
        if proc is None:
            return None
        try:
            conn.send(None)
        except (OSError, ValueError):
            pass
        try:
            proc.wait(timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(5)
        conn.close()
        return proc.returncode

    def close(self) -> None:
        self._end(30)


class _Slot:
    """A pool thread and the world it holds (its :class:`_Host`, or the :class:`_Remote` of its
    simulator process): for which scene (``key``), whose state (``owner``)."""

    def __init__(self, index: int, processes: bool):
        self.index = index
        self.host = _Remote(index) if processes else _Host()
        self.key = None  # the scene its world is built for (None: none built)
        self.owner: PooledWorld | None = None  # the episode in flight whose state it holds
        self.job = None
        self.wake = threading.Event()
        self.last = 0  # when it last took a job (the least recently used is rebuilt first)
        self.held_until = 0.0  # (monotonic) kept for its owner's next call until then
        self.switch_s = 0.0  # what its last build or restore for another episode took


class WorldPool:
    """``size`` threads, each holding at most one world at a time, shared by the episodes in
    flight; with ``processes``, each thread's world lives in a simulator process of its own."""

    def __init__(self, size: int, processes: bool = False):
        self.size = max(1, int(size))
        self.processes = bool(processes)
        self._lock = threading.Lock()
        self._pending: collections.deque = collections.deque()
        self._slots = [_Slot(i, self.processes) for i in range(self.size)]
        self._idle = list(self._slots)
        self._clock = 0
        self._tokens = itertools.count(1)
        self._closed = False
        self.stats = {"jobs": 0, "restored": 0, "built": 0, "kept": 0}
        self._threads = [threading.Thread(target=self._serve, args=(s,), name=f"quarc-world-{s.index}", daemon=True)
                         for s in self._slots]
        for t in self._threads:
            t.start()

    # -- the episodes' side ------------------------------------------------------------------------
    def world(self, kind: str, task, settings: Mapping[str, Any]) -> PooledWorld:
        """An episode's world ``kind`` for ``task`` with the run's ``settings``, served by the pool:
        by a world built for any task of the same scene (:func:`scene_key`)."""
        cls = WORLDS.load(kind)
        return PooledWorld(self, cls, scene_key(kind, task, settings), _Make(kind, task, dict(settings)), task)

    def run(self, episode: PooledWorld, op, *args):
        """``op`` (a World method's name, called with ``args``; ``"layout"``; or, without
        processes, a function of the world) on a pool thread, in a world in ``episode``'s state;
        its result (or its error)."""
        job = _Job(episode, op, args)
        with self._lock:
            if self._closed:
                raise RuntimeError("the world pool is closed")
            slot = self._free_slot_for(episode)
            if slot is None:
                self._pending.append(job)
            else:
                self._give(slot, job)
        if self.processes:  # a simulator process computes: this thread's gate slot is free meanwhile
            with gate.waiting():
                job.done.wait()
        else:  # (keeping the thread's slot of a gate, if it has one: the pool's thread computes for it)
            job.done.wait()
        if job.error is not None:
            raise job.error
        return job.result

    def release(self, episode: PooledWorld) -> None:
        """The episode has ended: the world that holds its state is free for any other."""
        with self._lock:
            slot = episode.home
            if slot is not None and slot.owner is episode:
                slot.owner = None
            episode.home = None
            episode.saved = None

    def close(self) -> None:
        """End the threads (each closes its world, and its simulator process)."""
        with self._lock:
            self._closed = True
            for s in self._slots:
                s.job = None
                s.wake.set()
        for t in self._threads:
            t.join(timeout=30)

    # -- scheduling (under the lock) ------------------------------------------------------------
    def _free_slot_for(self, episode: PooledWorld) -> _Slot | None:
        home = episode.home
        if home is not None and home in self._idle:
            return home
        now = time.monotonic()
        idle = [s for s in self._idle if s.owner is None or s.held_until <= now]  # not kept for another
        if not idle:
            return None
        same = [s for s in idle if s.key == episode.key and s.owner is None]
        if same:
            return same[0]
        same = [s for s in idle if s.key == episode.key]
        if same:
            return min(same, key=lambda s: s.last)
        empty = [s for s in idle if s.owner is None]
        return min(empty or idle, key=lambda s: s.last)

    def _next_for(self, slot: _Slot):
        """The pending job ``slot`` takes: one of its scene (a restore), else the oldest. (A pending
        job's episode has no world holding its state: a free one would have taken the job.)"""
        if not self._pending:
            return None
        if slot.key is not None:
            for j in self._pending:
                if j.episode.key == slot.key:
                    self._pending.remove(j)
                    return j
        return self._pending.popleft()

    def _take_next(self, slot: _Slot) -> None:
        nxt = None if self._closed else self._next_for(slot)
        if nxt is not None:
            self._give(slot, nxt)

    def _give(self, slot: _Slot, job: _Job) -> None:
        self._idle.remove(slot)
        slot.held_until = 0.0
        ep, prev = job.episode, slot.owner
        if prev is not None and prev is not ep:  # its state is saved by the slot's thread before the job
            prev.home = None
            prev.ready.clear()
            job.evict = prev
        if ep.home is not None and ep.home is not slot:  # (cannot be: an episode's home serves it)
            raise AssertionError("an episode's world is held by another thread")
        slot.owner, ep.home = ep, slot
        self._clock += 1
        slot.last = self._clock
        slot.job = job
        slot.wake.set()

    # -- the pool threads ------------------------------------------------------------------------
    def _serve(self, slot: _Slot) -> None:
        try:
            while True:
                slot.wake.wait()
                slot.wake.clear()
                job = slot.job
                if job is None:
                    return
                self._do(slot, job)
                with self._lock:
                    slot.job = None
                    self._idle.append(slot)
                    hold = (bool(self._pending) and slot.owner is not None and not self._closed
                            and slot.switch_s > HOLD_S)  # (a symbolic world switches in microseconds)
                    if hold:  # its episode's next call usually follows at once (check, execute, render)
                        slot.held_until = time.monotonic() + HOLD_S
                    else:
                        self._take_next(slot)
                if hold and not slot.wake.wait(HOLD_S):
                    with self._lock:
                        if slot.job is None and slot in self._idle:
                            slot.held_until = 0.0
                            self._take_next(slot)
        finally:
            slot.host.close()
            slot.key = None

    def _do(self, slot: _Slot, job: _Job) -> None:
        ep = job.episode
        try:
            if job.evict is not None:
                try:
                    job.evict.saved = slot.host.save()
                except BaseException as e:  # noqa: BLE001 - its state was in that world: the episode cannot go on
                    job.evict.lost = f"{e} (its state was in it: the episode cannot go on)"
                    slot.key = None  # (the world was discarded where it lived)
                finally:
                    job.evict.ready.set()
            ep.ready.wait()
            if ep.lost:
                raise SimulatorEnded(ep.lost)
            make = ep.make if slot.key != ep.key else None
            result, state, faults, done, switch = slot.host.serve(ep.token, ep.key, make, ep.saved, ep.faults,
                                                                  job.op, job.args)
            slot.key = ep.key
            for what in done:
                self.stats[what] += 1
            if switch is not None:
                slot.switch_s = switch
            ep.saved = None  # the world holds it now
            if faults is not ep.faults:  # (a simulator process's copy: as the call left it)
                vars(ep.faults).update(vars(faults))
            job.result = result
            ep.state_now = state
        except BaseException as e:  # noqa: BLE001 - the episode's error; this world is not trusted again
            job.error = e
            with self._lock:
                if slot.owner is ep:
                    slot.owner = None
                ep.home = None
            slot.key = None
        finally:
            self.stats["jobs"] += 1
            job.done.set()


@dataclasses.dataclass(eq=False)
class _Job:
    episode: PooledWorld
    op: Any
    args: tuple = ()
    result: Any = None
    error: BaseException | None = None
    evict: PooledWorld | None = None  # the episode whose state the world held: saved first
    done: threading.Event = dataclasses.field(default_factory=threading.Event)


class PooledWorld:
    """An episode's world whose simulator is one of a :class:`WorldPool`'s: the World interface
    (:class:`quarc.world.interface.World`), each call run in a pooled world restored to this
    episode's state. ``check`` leaves the world as it was (the interface's contract)."""

    records_video = False  # an episode with a video keeps a world of its own (quarc.eval.pool.world_for)
    saves_state = False  # (it is the pool's: not pooled again)

    def __init__(self, pool: WorldPool, world_class, key, make: Callable, task):
        self.takes_faults = world_class.takes_faults
        self.renders = world_class.renders
        self.run_settings = world_class.run_settings
        self.name = getattr(world_class, "name", world_class.__name__)
        self.task = task
        self.key, self.make = key, make
        self.token = next(pool._tokens)  # (how a world knows whose state it holds)
        self.faults = None  # the episode's FaultPlan (quarc.world.faults.install), given to the world at every call
        self.saved = None  # its state while no world holds it (None: as built)
        self.home: _Slot | None = None  # the thread whose world holds its state
        self.ready = threading.Event()  # cleared while that world is being saved for it
        self.ready.set()
        self.lost: str | None = None  # why its state is gone (its simulator process ended)
        self.state_now = None
        self._pool = pool
        self.layout = pool.run(self, "layout")

    def reset(self):
        return self._pool.run(self, "reset")

    @property
    def state(self):
        return self.state_now

    def check(self, skill: str):
        return self._pool.run(self, "check", skill)

    def execute(self, skill: str):
        return self._pool.run(self, "execute", skill)

    def render(self, width: int | None = None, height: int | None = None):
        return self._pool.run(self, "render", width, height)

    def close(self) -> None:
        self._pool.release(self)


# -- a worker's pool ---------------------------------------------------------------------------------
#: The environment variable that sets the worlds of a worker process's pool (0: none, a world per episode).
SIZE_ENV = "QUARC_WORLDS"


def _plain(o):
    return dataclasses.asdict(o) if dataclasses.is_dataclass(o) else str(o)


def scene_key(kind: str, task, settings: Mapping[str, Any]) -> tuple:
    """What a pooled world is built for: the world ``kind``, its class's scene of ``task``
    (``World.scene_of``: for MuJoCo and the symbolic world the bowls, so that paraphrases, other
    seeds and fault draws of a task share worlds) and the run ``settings``."""
    scene_of = getattr(WORLDS.load(kind), "scene_of", None)
    scene = scene_of(task) if scene_of is not None else task
    content = json.dumps(scene, sort_keys=True, default=_plain)
    return kind, hashlib.sha256(content.encode()).hexdigest(), json.dumps(dict(settings), sort_keys=True, default=str)


#: Without ``$QUARC_WORLDS``, a run whose episodes in flight would take more than this share of
#: the machine's memory with a world each gets a pool (one world per core).
AUTO_SHARE = 0.5


def physical_mb() -> float | None:
    """The machine's memory in MB (None where the system does not say)."""
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") / 2 ** 20
    except (ValueError, OSError, AttributeError):
        return None


def pool_size(cores: int, in_flight: int = 0, world_mb: float = 0.0, processes: bool = False) -> int:
    """The worlds of a worker process's pool: ``$QUARC_WORLDS`` when set (``auto``: one per core
    the process may use, ``cores``, and one more when they are in simulator processes,
    ``processes``: each waits on its socket between calls, and the one more keeps the cores busy
    meanwhile; 0: none). Unset: none (a world per episode), unless the run's ``in_flight``
    episodes with a world of ``world_mb`` each (the world class's ``world_mb``) would take more
    than :data:`AUTO_SHARE` of the machine's memory; then as for ``auto``. A pool costs CPU: every
    task of a suite has a scene of its own, so episodes of different scenes sharing a few worlds
    build one at most switches (1.4x the CPU per episode for a sixth of the memory at 32 in
    flight, docs/PERFORMANCE.md)."""
    auto = max(1, cores) + (1 if processes else 0)
    v = os.environ.get(SIZE_ENV)
    if v is None or v == "":
        mem = physical_mb()
        return auto if world_mb and mem and in_flight * world_mb > AUTO_SHARE * mem else 0
    return count_setting(SIZE_ENV, v, auto, "the worlds of a process's pool are a whole number or auto (0: no pool)")


#: The environment variable that says where a pool's worlds run: ``auto`` (the default: as the
#: world class prefers, its ``pool_processes``), ``threads`` (the worker's process) or
#: ``processes`` (a simulator process per world).
MODE_ENV = "QUARC_POOL"
MODES = ("auto", "threads", "processes")


def worlds_in_processes(world_class) -> bool:
    """Whether a pool of worlds of ``world_class`` keeps each in a simulator process of its own:
    ``$QUARC_POOL`` (``auto`` or unset: the class's ``pool_processes``). A bad value is refused
    (:class:`QuarcError`)."""
    v = os.environ.get(MODE_ENV, "").strip() or "auto"
    if v not in MODES:
        raise QuarcError(f"${MODE_ENV}={v!r}: a pool's worlds run in {', '.join(MODES[1:])} or auto"
                         f"{did_you_mean(v, MODES)}")
    if v == "auto":
        return bool(getattr(world_class, "pool_processes", False))
    return v == "processes"


def worker_cores(workers: int) -> int:
    """The cores each of a run's ``workers`` local processes may use (at least one)."""
    return max(1, cpu_count() // max(1, workers))


def process_size(workers: int, threaded: bool, cores: int | None = None, in_flight: int = 0,
                 world_mb: float = 0.0, processes: bool = False) -> int:
    """The worlds of the pool of one of a run's ``workers`` processes: :func:`pool_size` of its
    share of the cores (``cores``: what it has, when known) when its episodes run several at once
    in threads (``threaded``), else none (``$QUARC_WORLDS`` is checked either way: a bad value is
    refused, not ignored). ``in_flight``, ``world_mb``: the run's episodes in flight in all and
    what a world of its own costs each, and whether the worlds would be in simulator processes
    (:func:`pool_size`)."""
    n = pool_size(cores if cores is not None else worker_cores(workers), in_flight, world_mb, processes)
    return n if threaded else 0


def by_scene(keys, scene_of_key: Callable) -> list:
    """``keys`` reordered so that those of one scene (``scene_of_key(key)``) follow one another,
    scenes in the order of their first key, keys of a scene in their order: the episodes in flight
    together then share the pool's worlds (a restore, not a build). Which episodes run is the
    same; only when each starts changes."""
    groups: dict = {}
    for k in keys:
        groups.setdefault(scene_of_key(k), []).append(k)
    return [k for g in groups.values() for k in g]


def make_world(pool: WorldPool | None, kind: str, task, settings: Mapping[str, Any], *, video: bool):
    """The world of an episode: from ``pool`` (a worker's) when there is one, the world class
    saves its state and no video is recorded; else a world of its own."""
    if pool is None or video or not pooled(WORLDS.load(kind)):
        return create_world(kind, task, settings)
    return pool.world(kind, task, settings)
