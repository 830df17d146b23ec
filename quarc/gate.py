"""The cores of a process, shared by the episodes it runs in threads.

Many episodes in flight in one process spend most of their time waiting on a model. When each
computes in its own thread whenever its answer comes, tens of threads contend for the GIL: every
MuJoCo call releases it and must take it back behind the others, and the process spends its
time switching threads. A :class:`Gate` lets at most ``slots`` of its threads compute at once: a
thread runs its episode holding a slot (:meth:`Gate.held`) and lets the slot go for as long as it
waits on something that needs no core of this process (:func:`waiting`: a model's answer, a
person, a pooled world in a simulator process). A thread that waits on a pooled world in the
pool's own thread keeps its slot: that thread computes for it (:meth:`quarc.eval.pool.WorldPool.run`).
A thread that holds no slot (the main thread, a thread of no gate) waits and computes as before.

``$QUARC_SLOTS`` sets the slots of a worker process's gate: ``auto`` (the default) one per core
the process may use, a number, or 0 for no gate (every thread computes whenever it can).
"""

from __future__ import annotations

import contextlib
import os
import threading

from quarc.errors import QuarcError

SLOTS_ENV = "QUARC_SLOTS"
_LOCAL = threading.local()


def count_setting(name: str, value: str, auto: int, what: str) -> int:
    """``value`` of ``$name``, a setting that is ``auto`` (then ``auto``) or a whole number >= 0;
    anything else is refused (:class:`QuarcError`, ``what`` the values it takes)."""
    if value == "auto":
        return auto
    try:
        n = int(value)
    except ValueError:
        n = -1
    if n < 0:
        raise QuarcError(f"${name}={value!r}: {what}")
    return n


def slots(cores: int) -> int:
    """The slots of the gate of a worker process that may use ``cores`` cores: ``$QUARC_SLOTS``
    (unset or ``auto``: ``cores``; 0: no gate). A bad value is refused (:class:`QuarcError`)."""
    v = os.environ.get(SLOTS_ENV, "").strip()
    return count_setting(SLOTS_ENV, v or "auto", max(1, int(cores)),
                         "the episodes of a process that compute at once are a whole number or auto "
                         "(one per core; 0: no limit)")


class Gate:
    """At most ``slots`` threads computing at once (see the module's notes). A slot given back
    goes to whichever thread takes it first, often the one that gave it back (an episode that
    ended, starting the next): handing slots on in the order asked for was measured slower
    (0.81 against 0.88 of the model bound at 32 in flight, docs/PERFORMANCE.md), since the
    thread it goes to must first be woken."""

    def __init__(self, slots: int):
        if int(slots) < 1:
            raise ValueError(f"a gate needs at least one slot, not {slots}")
        self._sem = threading.Semaphore(int(slots))

    @contextlib.contextmanager
    def held(self):
        """The calling thread computes with a slot for the block (it waits for one first)."""
        if getattr(_LOCAL, "gate", None) is not None:
            raise RuntimeError("this thread already runs under a gate")
        self._sem.acquire()
        _LOCAL.gate, _LOCAL.held = self, True
        try:
            yield
        finally:
            if _LOCAL.held:
                self._sem.release()
            _LOCAL.gate, _LOCAL.held = None, False


def computing(gate: Gate | None):
    """``gate.held()``, or nothing for no gate (``None``)."""
    return gate.held() if gate is not None else contextlib.nullcontext()


@contextlib.contextmanager
def waiting():
    """The calling thread lets its slot go for the block, and takes one back after it (a thread
    of no gate: nothing)."""
    gate = getattr(_LOCAL, "gate", None)
    if gate is None or not _LOCAL.held:
        yield
        return
    gate._sem.release()
    _LOCAL.held = False
    try:
        yield
    finally:
        gate._sem.acquire()
        _LOCAL.held = True
