"""Truthful feedback (quarc.world.fixes): over the wrong-plan corpus, every refused step's fixes
can be carried out and remove their conditions, or the message says nothing can."""

from __future__ import annotations

from functools import lru_cache

import pytest

from quarc.eval.episode import EpisodeLoop
from quarc.suites import load_tasks
from quarc.world.affordance import FINAL
from quarc.world.fixes import another_way, follow, holds
from quarc.world.layout import DEFAULT_LAYOUT as L
from quarc.world.preconditions import check
from quarc.world.specs import attempt
from wrong_plans import MUTATIONS, compact_corpus, mutate


def _tasks(src):
    ts = load_tasks(src)
    return list(getattr(ts, "tasks", ts))


def converges(s, skill, rounds: int = 6) -> bool:
    """Following a fix of the message (the skills of one failure's fix, in order), then the next
    message's, makes ``skill`` feasible, or a message on the way says it cannot be."""
    aff = check(s, skill)
    if aff.feasible or any(f.final for f in aff.failures):
        return True
    todo = [f for f in aff.failures if not f.moot]
    if not todo:
        return True  # only 'already done': nothing to fix
    if rounds == 0:
        return False
    return any(converges(e, skill, rounds - 1) for f in todo for e in follow(s, f.remedy, L))


@lru_cache(maxsize=None)
def _nothing_undoes(f, s) -> bool:
    return another_way(f, s, L) is None


def refusals(task, plan):
    """(state before, outcome) of every refused step of ``plan`` on ``task`` (symbolic)."""
    loop = EpisodeLoop(task, step_limit=len(plan) + 1, no_return=False)
    out = []
    for skill in plan:
        if skill == "DONE":
            break
        before = loop.world.state
        rec = loop.record(skill)
        if not rec.outcome.feasible:
            out.append((before, rec.outcome))
    return out


def check_truth(task, plan) -> int:
    n = 0
    for s, o in refusals(task, plan):
        n += 1
        for f in o.affordance.failures:
            where = f"{task.id} {plan} {o.skill}: {f}"
            if f.final:
                assert str(f).count(FINAL) == 1, where
                if f.predicate != "skill":
                    assert _nothing_undoes(f, s), where
            elif f.moot:
                assert attempt(o.skill, s, L).course.no_effect, where
            else:
                assert f.remedy is not None and holds(f, s, L), where
        assert converges(s, o.skill), f"{task.id} {plan} {o.skill}: {o.affordance.feedback}"
    return n


def _corpus(tasks):
    return [(t, p) for t in tasks for k in MUTATIONS if (p := mutate(t, k)) is not None and p != list(t.answer)]


@pytest.mark.parametrize("src", ["quarc", "quarc-plus", "v1"])
def test_compact_corpus(src, v1_path):
    tasks = _tasks(v1_path if src == "v1" else src)
    by_id = {t.id: t for t in tasks}
    n = sum(check_truth(by_id[tid], plan) for tid, _, plan in compact_corpus(tasks))
    assert n > 10


@pytest.mark.slow
@pytest.mark.parametrize("src", ["quarc", "quarc-plus", "v1"])
def test_whole_corpus(src, v1_path):
    tasks = _tasks(v1_path if src == "v1" else src)
    n = sum(check_truth(t, p) for t, p in _corpus(tasks))
    assert n > 100


def test_the_deadlock_says_it_cannot_be_undone():
    """The issue's deadlock: an empty bowl pulled into the middle first; the far source cannot be
    pulled after it, and (without a dumbwaiter bowl to put it in) nothing moves the empty bowl."""
    from test_noreturn import _deadlock

    t, empty, far = _deadlock(_tasks("quarc-plus"))
    plan = [f"move_to_{empty}_bowl", "pull_bowl_closer", f"move_to_{far}_bowl", "pull_bowl_closer"]
    (s, o), = refusals(t, plan)
    f = o.affordance.failed("staging_free")
    assert f is not None and "move the" not in f.fix
    alt = another_way(f, s, L)
    if alt is None:
        assert f.final and f.fix == f"{FINAL}: leave the {far} bowl where it is"
    else:  # the door can open and the dumbwaiter is empty: the empty bowl can go into it
        assert f.remedy == alt and "put_bowl_into_dumbwaiter" in alt and holds(f, s, L)
