"""Replaying given plans (lists of skill names) on tasks, and reading plan files."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from quarc.eval.episode import Episode, run_episode
from quarc.eval.planfile import PlanEntry, read_plans  # noqa: F401  (the plan file reader, re-exported)
from quarc.eval.rows import tags
from quarc.planners.scripted import ScriptedPlanner
from quarc.tasks.model import Task
from quarc.tasks.skills import normalise_plan  # noqa: F401  (re-exported: quarc render-task, tests)
from quarc.world.worlds import create_for_run


def replay(task: Task, plan, sim: str = "symbolic", settings: Mapping[str, Any] | None = None,
           no_return: bool = True, **world_options) -> tuple[Episode, list[str]]:
    """Execute ``plan`` on ``task`` in the named world and judge it; returns (episode, notes).

    ``settings`` are run settings the world takes if it declares them (``physics``);
    ``no_return=False`` skips the point-of-no-return search (a verdict alone needs none);
    ``world_options`` go to the world in any case."""
    steps, notes = normalise_plan(plan, task.colors)
    world = create_for_run(sim, task, settings or {}, **world_options)
    try:
        ep = run_episode(task, ScriptedPlanner(steps[:-1]), world, step_limit=len(steps), no_return=no_return)
    finally:
        world.close()
    return ep, notes


def result_row(ep: Episode, notes=()) -> dict:
    """The JSON object ``quarc replay`` writes for one plan."""
    v = ep.verdict
    return {
        "task": ep.task.id,
        "category": ep.task.category.title,
        "category_key": ep.task.category.key,
        "success": v.success,
        "steps": v.steps,
        "reference_steps": v.reference_steps,
        "reasons": list(v.reasons),
        "plan": ep.plan,
        "notes": list(notes),
        "effects": [s.outcome.effect for s in ep.steps if s.outcome is not None],
        **tags(ep.task),
        **ep.reachability,
    }
