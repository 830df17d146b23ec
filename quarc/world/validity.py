"""Whether a task can be scored at all: its reference answer must pass the judge, and the judge
must be able to tell it from doing nothing.

A task whose reference achieves nothing the judge checks (no food moved, no bowl in the
dumbwaiter: a bowl misplaced off the reach of every skill, a misspelt ``toppings`` key that left
the source bowl empty) would let ``["DONE"]`` succeed, so every planner would score on it
without doing anything. A task whose reference fails the judge cannot be passed by anyone.
Either is invalid, with the reason. The task readers call :func:`reference_problem` on every
task they read (by name: :data:`quarc.tasks.sources.TASK_CHECKS`).
"""

from __future__ import annotations

from functools import lru_cache

from quarc.tasks.model import Task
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
