"""Whether a task can be scored at all: its reference answer must pass the judge, and the judge
must be able to tell it from doing nothing.

A task whose reference achieves nothing the judge checks (no food moved, no bowl in the
dumbwaiter: a bowl misplaced off the reach of every skill, a misspelt ``toppings`` key that left
the source bowl empty) would let ``["DONE"]`` succeed, so every planner would score on it
without doing anything. A task whose reference fails the judge cannot be passed by anyone.
Either is invalid, with the reason. :func:`load_tasks` reads a source (a suite name, a task file
or a folder: :func:`quarc.tasks.sources.read_tasks`, which needs no world) and checks every task
it read so; the evaluation, ``quarc replay``, the Gymnasium env, ``quarc tasks`` and the web app
load their tasks through it.
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

from quarc.tasks.model import InvalidTask, Task, TaskSet
from quarc.tasks.sources import read_tasks
from quarc.world.goal import goal_for
from quarc.world.judge import judge
from quarc.world.state import initial_state


@lru_cache(maxsize=4096)  # a task is immutable; the same suite is read again and again in one process
def reference_problem(task: Task) -> str | None:
    """Why ``task`` cannot be scored, or None when it can."""
    goal = goal_for(task)  # replays the reference once; its final state is the reference's outcome
    v = judge(task, goal.reference_state, task.reference_steps, done=True, goal=goal)
    if not v.success:
        return "its reference answer fails the judge: " + "; ".join(v.reasons)
    if judge(task, initial_state(task), 1, done=True, goal=goal).success:
        why = "; ".join(goal.notes) or "no food is moved and no bowl is sent"
        return f"its reference answer achieves nothing the judge checks (DONE alone would succeed): {why}"
    return None


def checked(ts: TaskSet) -> TaskSet:
    """``ts`` with every task :func:`reference_problem` finds a reason against moved to its
    invalid tasks (after those the reader found), with that reason."""
    keep, invalid = [], list(ts.invalid)
    for t in ts.tasks:
        why = reference_problem(t)
        if why:
            invalid.append(InvalidTask(t.id, why, t.source))
        else:
            keep.append(t)
    return TaskSet(keep, invalid, ts.source, ts.version)


def load_tasks(src: str | Path, seed: int = 0) -> TaskSet:
    """Read every task of ``src`` (:func:`quarc.tasks.sources.read_tasks`) and check each with the
    judge (:func:`checked`); invalid tasks are listed in ``TaskSet.invalid`` with a reason."""
    return checked(read_tasks(src, seed))
