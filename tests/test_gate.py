"""The cores of a process shared by its episodes in threads (quarc.gate): at most ``slots`` of a
gate's threads compute at once, a thread that waits on a model or a person lets its slot go
meanwhile, and a run's rows are those of a run without the gate."""

from __future__ import annotations

import asyncio
import threading
import time

import pytest

from quarc import gate
from quarc.errors import QuarcError


class _Meter:
    """How many threads are between ``enter`` and ``leave`` at once, at most."""

    def __init__(self):
        self._lock = threading.Lock()
        self.now = self.most = 0

    def enter(self):
        with self._lock:
            self.now += 1
            self.most = max(self.most, self.now)

    def leave(self):
        with self._lock:
            self.now -= 1


def _threads(n, target):
    ts = [threading.Thread(target=target, args=(i,)) for i in range(n)]
    for t in ts:
        t.start()
    for t in ts:
        t.join(30)
    assert not any(t.is_alive() for t in ts)


@pytest.mark.parametrize("slots", [1, 2, 3])
def test_at_most_slots_threads_compute_at_once_and_a_waiting_thread_counts_for_none(slots):
    g, computing, waiting_ = gate.Gate(slots), _Meter(), _Meter()

    def body(_i):
        with g.held():
            for _ in range(3):
                computing.enter()
                time.sleep(0.01)  # computing, with a slot
                computing.leave()
                with gate.waiting():  # e.g. on a model: others compute meanwhile
                    waiting_.enter()
                    time.sleep(0.02)
                    waiting_.leave()

    _threads(8, body)
    assert computing.most == slots
    assert waiting_.most > slots  # more wait at once than compute: waiting took no slot


def test_waiting_outside_a_gate_does_nothing_and_a_thread_holds_one_gate():
    with gate.waiting():  # (no gate: nothing to let go)
        pass
    g = gate.Gate(1)
    with g.held():
        with pytest.raises(RuntimeError, match="already"):
            with gate.Gate(1).held():
                pass
    with g.held():  # the slot was given back
        pass
    with pytest.raises(ValueError):
        gate.Gate(0)


def test_a_slot_is_given_back_when_the_episode_raises():
    g = gate.Gate(1)
    with pytest.raises(KeyError):
        with g.held():
            with gate.waiting():
                raise KeyError("inside the wait")
    assert g._sem.acquire(blocking=False)  # given back


@pytest.mark.parametrize("value, cores, want", [(None, 2, 2), ("", 3, 3), ("auto", 4, 4), ("1", 4, 1),
                                                ("6", 2, 6), ("0", 2, 0), (" 2 ", 8, 2)])
def test_slots_from_the_environment(monkeypatch, value, cores, want):
    if value is None:
        monkeypatch.delenv("QUARC_SLOTS", raising=False)
    else:
        monkeypatch.setenv("QUARC_SLOTS", value)
    assert gate.slots(cores) == want


@pytest.mark.parametrize("value", ["-1", "two", "1.5", "auto,2"])
def test_a_bad_quarc_slots_is_refused(monkeypatch, value):
    monkeypatch.setenv("QUARC_SLOTS", value)
    with pytest.raises(QuarcError, match="QUARC_SLOTS"):
        gate.slots(2)


@pytest.mark.parametrize("slots", [0, 1, 2])
def test_in_threads_computes_at_most_slots_episodes_at_once_and_yields_every_row_once(slots):
    from quarc.eval.inflight import in_threads

    computing = _Meter()

    def run(key):
        computing.enter()
        time.sleep(0.005)
        computing.leave()
        with gate.waiting():
            time.sleep(0.01)
        computing.enter()
        time.sleep(0.005)
        computing.leave()
        return key

    rows = list(in_threads(run, range(40), 8, slots=slots))
    assert sorted(rows) == list(range(40))
    if slots:
        assert computing.most == slots
    else:  # no gate: as many compute at once as happen to
        assert computing.most > 2


def test_a_thread_waiting_on_the_model_loop_lets_its_slot_go():
    """Two episodes with one slot between them, each waiting 0.3 s on the model loop: they wait
    at the same time (0.3 s in all, not 0.6)."""
    from quarc.models import aio

    g = gate.Gate(1)

    def body(_i):
        with g.held():
            aio.run(asyncio.sleep(0.3))

    t0 = time.perf_counter()
    _threads(2, body)
    assert time.perf_counter() - t0 < 0.55


def test_a_model_calls_latency_is_the_requests_not_the_wait_for_a_core_after_it():
    """An answer that comes while the only slot is another episode's waits for it, and that wait
    is the harness's, not the model's: the call's ``latency_s`` is timed in the request."""
    from fake_openai import FakeOpenAI

    from quarc.models import create
    from quarc.models.base import Message

    g, asked, out = gate.Gate(1), threading.Event(), {}
    with FakeOpenAI() as server:
        model = create("fake-model", base_url=server.url, timeout=5.0, max_retries=0)
        model.complete([Message("user", "warm up")])  # (the client's first request sets it up)
        server.script = ["slow:0.1"]

        def caller():
            with g.held():
                asked.set()
                t0 = time.perf_counter()
                c = model.complete([Message("user", "hello")])
                out["wall"], out["latency"] = time.perf_counter() - t0, c.latency_s

        def hog():
            asked.wait(5)
            time.sleep(0.03)  # the caller's request is out: take the slot it let go, and keep it
            with g.held():
                time.sleep(0.6)

        ts = [threading.Thread(target=caller), threading.Thread(target=hog)]
        for t in ts:
            t.start()
        for t in ts:
            t.join(30)
    assert out["wall"] > 0.55  # it waited for the slot after its answer...
    assert 0.1 <= out["latency"] < 0.45  # ...which its latency does not count


@pytest.mark.parametrize("value", ["-1", "some", "1.5"])
def test_bench_sweep_refuses_a_bad_slots_option_in_one_line(capsys, value):
    from quarc.apps.cli import main

    with pytest.raises(SystemExit) as e:
        main(["bench", "sweep", "--slots", value, "--sim", "symbolic"])
    assert e.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert "--slots" in err[-1] and "auto or a whole number" in err[-1]
