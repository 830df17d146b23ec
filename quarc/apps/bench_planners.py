"""``quarc bench planners``: every model planner closed loop with two scripted models, one that
answers the task's reference and one that answers its first typical mistake, each in the
planner's own output format (:func:`quarc.apps.bench_loop.reference_answers`).

It measures the planners' machinery on a suite (parsing, the sequence buffer, the affordance
check, the vote: whether a planner carries a model that knows the answer through every task, and
what it does with one that makes the task's typical mistake), not a model.
"""

from __future__ import annotations

import time
from dataclasses import replace

from quarc.apps.bench_loop import reference_answers
from quarc.suites.variant_checks import typical_mistakes
from quarc.eval.episode import run_episode
from quarc.models.scripted import ScriptedModel
from quarc.planners import create, factory
from quarc.suites import load_tasks
from quarc.world.worlds import create_for_run

MODEL_PLANNERS = ("naive-llm", "naive-mllm", "cot", "cot-sc", "cot-sc-sa", "sc-sample")


def bench_planners(tasks: str = "quarc-plus", planners=MODEL_PLANNERS, limit: int | None = None) -> dict:
    """``{"reference"|"mistake": {planner: {success, episodes, steps, calls, calls_per_step}}}``
    in the symbolic world, with the wall time."""
    ts = load_tasks(tasks)
    chosen = ts.tasks[:limit] if limit else ts.tasks
    out: dict = {"reference": {}, "mistake": {}}
    t0 = time.perf_counter()
    for task in chosen:
        answers = {"reference": task.answer, "mistake": tuple(typical_mistakes(task)[0])}
        for label, answer in answers.items():
            scripted = replace(task, answer=answer)
            for p in planners:
                model = ScriptedModel(reference_answers(scripted, factory(p).mode.output == "sequence"))
                world = create_for_run("symbolic", task, {})
                try:
                    ep = run_episode(task, create(p, model=model), world)
                finally:
                    world.close()
                c = out[label].setdefault(p, {"success": 0, "episodes": 0, "steps": 0, "calls": 0})
                c["episodes"] += 1
                c["success"] += bool(ep.verdict.success)
                c["steps"] += len(ep.steps)
                c["calls"] += len(model.calls)
    for part in out.values():
        for c in part.values():
            c["calls_per_step"] = round(c["calls"] / max(1, c["steps"]), 3)
    return {"tasks": tasks, "episodes": len(chosen), "seconds": round(time.perf_counter() - t0, 1), **out}
