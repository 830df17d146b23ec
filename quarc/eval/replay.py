"""Replaying given plans (lists of skill names) on tasks, and reading plan files."""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from quarc.errors import PlanFileError
from quarc.eval.episode import Episode, run_episode
from quarc.planners.scripted import ScriptedPlanner
from quarc.tasks.model import Task
from quarc.tasks.skills import DONE, PLACEHOLDER, normalise_skill
from quarc.world.worlds import create_for_run


@dataclass(frozen=True)
class PlanEntry:
    task: str
    plan: tuple[str, ...]
    line: int = 0


def read_plans(path: str | Path) -> list[PlanEntry]:
    """Read a JSONL file of ``{"task": "<id>", "plan": ["skill", ...]}`` (other keys ignored)."""
    p = Path(path)
    try:
        lines = p.read_text("utf-8").splitlines()
    except (OSError, UnicodeDecodeError) as e:
        raise PlanFileError(f"cannot read plan file {p}: {e}") from e
    out = []
    for n, line in enumerate(lines, 1):
        if not line.strip():
            continue
        try:
            obj = json.loads(line)
        except json.JSONDecodeError as e:
            raise PlanFileError(f"{p}:{n}: not a JSON object: {e.msg}") from e
        if not isinstance(obj, dict) or not isinstance(obj.get("task"), str):
            raise PlanFileError(f'{p}:{n}: each line needs a "task" id string')
        plan = obj.get("plan")
        if not isinstance(plan, list) or not all(isinstance(s, str) for s in plan):
            raise PlanFileError(f'{p}:{n}: "plan" must be a list of skill names')
        out.append(PlanEntry(obj["task"], tuple(plan), n))
    if not out:
        raise PlanFileError(f"plan file {p} holds no plans")
    return out


def normalise_plan(plan, colors) -> tuple[list[str], list[str]]:
    """Canonical skill names for ``plan``, and a note for each change.

    Placeholder ``empty`` steps are dropped; text that names no skill is kept as it is (it will
    be executed as a step with no effect); steps after DONE are ignored; a plan without DONE
    ends with one.
    """
    steps, notes = [], []
    for i, raw in enumerate(plan, 1):
        skill, note = normalise_skill(raw, colors)
        if skill is None and raw.strip().lower() == PLACEHOLDER:
            notes.append(f"step {i}: {note}")
            continue
        if note:
            notes.append(f"step {i}: {note}")
        steps.append(skill if skill is not None else raw)
        if skill == DONE:
            if i < len(plan):
                notes.append(f"ignored {len(plan) - i} step(s) after DONE")
            break
    if not steps or steps[-1] != DONE:
        steps.append(DONE)
        notes.append("the plan does not end with DONE; its end is taken as DONE")
    return steps, notes


def replay(task: Task, plan, sim: str = "symbolic", settings: Mapping[str, Any] | None = None,
           **world_options) -> tuple[Episode, list[str]]:
    """Execute ``plan`` on ``task`` in the named world and judge it; returns (episode, notes).

    ``settings`` are run settings the world takes if it declares them (``physics``);
    ``world_options`` go to the world in any case."""
    steps, notes = normalise_plan(plan, task.colors)
    world = create_for_run(sim, task, settings or {}, **world_options)
    try:
        ep = run_episode(task, ScriptedPlanner(steps[:-1]), world, step_limit=len(steps))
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
    }
