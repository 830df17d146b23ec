"""The closed-loop episode: observe -> plan -> execute, until DONE or the step limit; then judge."""

from __future__ import annotations

import time
import traceback
from dataclasses import dataclass, field

from quarc.planners.base import Observation, Planner
from quarc.tasks.model import Task
from quarc.world.dynamics import Outcome
from quarc.world.goal import goal_for
from quarc.world.judge import EXTRA_STEPS, Verdict, judge
from quarc.world.skills import DONE, skill_set
from quarc.world.symbolic import SymbolicWorld


@dataclass
class StepRecord:
    index: int
    skill: str
    outcome: Outcome | None  # None for DONE
    trace: dict = field(default_factory=dict)
    wall_s: float = 0.0  # planning time (observation to decision)
    exec_s: float = 0.0  # executing the skill in the world
    render_s: float = 0.0  # rendering and encoding the observation image
    image: str | None = None  # where the observation image of this step was saved

    def to_dict(self) -> dict:
        return {"index": self.index, "skill": self.skill, "wall_s": round(self.wall_s, 6),
                "exec_s": round(self.exec_s, 6), "render_s": round(self.render_s, 6), "image": self.image,
                "outcome": self.outcome.to_dict() if self.outcome else None, "trace": self.trace}


def encode_png(rgb) -> bytes:
    """PNG bytes of an H x W x 3 uint8 array."""
    import io

    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(rgb).save(buf, format="PNG", compress_level=1)
    return buf.getvalue()


@dataclass
class Episode:
    task: Task
    planner: str
    steps: list[StepRecord]
    verdict: Verdict
    done: bool
    error: str | None = None
    wall_s: float = 0.0
    model_calls: int = 0
    tokens: int = 0
    error_trace: str | None = None
    final_image: str | None = None
    error_kind: str | None = None  # quarc.eval.rows.ErrorKind of ``error``

    @property
    def plan(self) -> list[str]:
        return [s.skill for s in self.steps]

    def to_dict(self) -> dict:
        return {
            "task": self.task.id, "category": self.task.category.title, "category_key": self.task.category.key,
            "planner": self.planner, "success": self.verdict.success, "reasons": list(self.verdict.reasons),
            "steps": self.verdict.steps, "reference_steps": self.verdict.reference_steps, "plan": self.plan,
            "done": self.done, "error": self.error, "wall_s": round(self.wall_s, 4),
            "model_calls": self.model_calls, "tokens": self.tokens,
        }


def run_episode(
    task: Task,
    planner: Planner,
    world=None,
    step_limit: int | None = None,
    extra_steps: int = EXTRA_STEPS,
    image_size: tuple[int, int] | None = None,
    image_sink=None,
) -> Episode:
    """Run ``planner`` on ``task`` in ``world`` (symbolic by default) and judge the result.

    ``step_limit`` (default: reference length + ``extra_steps``) bounds the number of skills,
    DONE included. A planner that raises ends the episode; the error is recorded as its reason.
    With ``image_size`` (width, height) the world renders an observation before every decision
    (given to planners that use images) and after the last step; ``image_sink(step, png_bytes)``
    may store each image and return its path.
    """
    world = world or SymbolicWorld(task)
    limit = step_limit if step_limit is not None else task.reference_steps + extra_steps
    goal = goal_for(task)  # the task's meaning, from the symbolic model; the world decides only what is achieved
    t0 = time.perf_counter()
    world.reset()
    planner.reset(task)
    skills = skill_set(task.colors)
    steps: list[StepRecord] = []
    done, error, error_trace, calls, tokens, kind = False, None, None, 0, 0, None

    def observe_image(step: int):
        if image_size is None:
            return None, None, 0.0
        tr = time.perf_counter()
        rgb = world.render(*image_size)
        if rgb is None:
            return None, None, time.perf_counter() - tr
        png = encode_png(rgb)
        path = image_sink(step, png) if image_sink else None
        return png, path, time.perf_counter() - tr

    while len(steps) < limit:
        png, path, t_render = observe_image(len(steps) + 1)
        obs = Observation(
            task_id=task.id, instruction=task.instruction, objects=tuple(task.object_list()), skills=skills,
            step=len(steps) + 1, step_limit=limit, history=tuple(s.skill for s in steps),
            outcomes=tuple(s.outcome for s in steps if s.outcome is not None), state=world.state,
            check=world.check, image=png if planner.uses_image else None, image_path=path,
        )
        ts = time.perf_counter()
        try:
            d = planner.act(obs)
        except Exception as e:  # a planner's failure is a recorded task failure, not a crash
            error = f"planner {planner.name!r} failed at step {obs.step}: {type(e).__name__}: {e}"
            error_trace = traceback.format_exc(limit=5)
            from quarc.eval.rows import error_kind

            kind = error_kind(e)
            break
        calls += d.model_calls
        tokens += d.tokens
        t_plan = time.perf_counter() - ts
        if d.skill == DONE:
            steps.append(StepRecord(obs.step, DONE, None, d.trace, t_plan, 0.0, t_render, path))
            done = True
            break
        te = time.perf_counter()
        outcome = world.execute(d.skill)
        steps.append(StepRecord(obs.step, d.skill, outcome, d.trace, t_plan, time.perf_counter() - te, t_render, path))
    final_image = steps[-1].image if steps and steps[-1].skill == DONE else None
    if image_size is not None and final_image is None:
        _, final_image, _ = observe_image(len(steps) + 1)
    verdict = judge(task, world.state, len(steps), done=done, goal=goal, layout=world.layout, extra_steps=extra_steps)
    if error:
        verdict = Verdict(False, (error, *verdict.reasons), verdict.steps, verdict.reference_steps, verdict.achieved, verdict.notes)
    return Episode(task, planner.name, steps, verdict, done, error, time.perf_counter() - t0, calls, tokens,
                   error_trace, final_image, kind)
