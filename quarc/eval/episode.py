"""The closed-loop episode: observe -> plan -> execute, until DONE or the step limit; then judge."""

from __future__ import annotations

import time
import traceback
from dataclasses import dataclass, field

from quarc.eval.noreturn import NoReturn
from quarc.eval.rows import error_kind
from quarc.planners.base import Observation, Planner, encode_png
from quarc.planners.stats import EpisodeStats, StepStats
from quarc.tasks.model import Task
from quarc.world.dynamics import Outcome
from quarc.world.faults import FaultPlan, install
from quarc.world.goal import goal_for
from quarc.world.verify import verify
from quarc.world.judge import EXTRA_STEPS, Verdict, judge
from quarc.tasks.skills import DONE, skill_set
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
    verified: tuple[str, ...] = ()  # what the verification of its effect found wrong (quarc.world.verify)
    stats: StepStats = field(default_factory=StepStats)  # what choosing it cost (the planner's Decision.stats)

    def to_dict(self) -> dict:
        return {"index": self.index, "skill": self.skill, "wall_s": round(self.wall_s, 6),
                "exec_s": round(self.exec_s, 6), "render_s": round(self.render_s, 6), "image": self.image,
                "outcome": self.outcome.to_dict() if self.outcome else None, "trace": self.trace,
                **({"verified": list(self.verified)} if self.verified else {})}


@dataclass
class Episode:
    task: Task
    planner: str
    steps: list[StepRecord]
    verdict: Verdict
    done: bool
    error: str | None = None
    wall_s: float = 0.0
    error_trace: str | None = None
    final_image: str | None = None
    error_kind: str | None = None  # quarc.eval.rows.ErrorKind of ``error``
    injected: list[dict] | None = None  # with --faults: the faults that struck (quarc.world.faults.Injected)
    perturbed: list[dict] | None = None  # with --perturb: what the object list got wrong
    reachability: dict = field(default_factory=dict)  # unsolvable_from / unsolvable_unknown (quarc.eval.noreturn)

    @property
    def plan(self) -> list[str]:
        return [s.skill for s in self.steps]

    @property
    def stats(self) -> EpisodeStats:
        """Its steps' statistics added up (what its result row records)."""
        return EpisodeStats.of(s.stats for s in self.steps)

    @property
    def model_calls(self) -> int:
        return self.stats.model_calls

    @property
    def tokens(self) -> int:
        return self.stats.tokens

    def to_dict(self) -> dict:
        return {
            "task": self.task.id, "category": self.task.category.title, "category_key": self.task.category.key,
            "planner": self.planner, "success": self.verdict.success, "reasons": list(self.verdict.reasons),
            "steps": self.verdict.steps, "reference_steps": self.verdict.reference_steps, "plan": self.plan,
            "done": self.done, "error": self.error, "wall_s": round(self.wall_s, 4),
            "model_calls": self.model_calls, "tokens": self.tokens, **self.reachability,
        }


class EpisodeLoop:
    """One episode of ``task`` in ``world``, a step at a time: observe, then record the chosen skill
    (executed unless it is DONE), until DONE, an error or the step limit; then :meth:`finish`
    judges it. :func:`run_episode` drives it with a planner, the Gymnasium env with actions.

    ``step_limit`` (default: reference length + ``extra_steps``) bounds the number of skills,
    DONE included. With ``image_size`` (width, height) the world renders an observation before
    every decision and after the last step; ``image_sink(step, png_bytes)`` may store each image
    and return its path.

    ``faults``: the episode's :class:`~quarc.world.faults.FaultPlan` (installed in the world; each
    fault that strikes adds its recovery steps to the step limit and to the judge's allowance).
    ``objects`` and ``perturbed``: the object list the planner is given instead of the task's
    (a perturbed detector, :func:`quarc.world.perception.perceive`) and what it gets wrong.
    ``no_return``: after each executed step, decide whether the goal is still reachable within
    the judge's allowance (:mod:`quarc.eval.noreturn`; on by default).
    """

    def __init__(self, task: Task, world=None, step_limit: int | None = None, extra_steps: int = EXTRA_STEPS,
                 image_size: tuple[int, int] | None = None, image_sink=None, faults: FaultPlan | None = None,
                 objects: list[str] | None = None, perturbed: list[dict] | None = None, no_return: bool = True):
        self.task = task
        self.world = world or SymbolicWorld(task)
        self.limit = step_limit if step_limit is not None else task.reference_steps + extra_steps
        self.extra_steps = extra_steps
        self.image_size, self.image_sink = image_size, image_sink
        self.goal = goal_for(task)  # the task's meaning, from the symbolic model; the world decides only what is achieved
        self.t0 = time.perf_counter()
        self.world.reset()
        self.faults = faults
        install(self.world, faults)
        self.objects = tuple(objects) if objects is not None else tuple(task.object_list())
        self.perturbed = perturbed
        self.skills = skill_set(task.colors)
        self.steps: list[StepRecord] = []
        self.done = False
        self.error: str | None = None
        self.error_trace: str | None = None
        self.error_kind: str | None = None
        self._image: tuple[str | None, float] = (None, 0.0)  # the last observation's image path, render time
        self.no_return = NoReturn(self.goal, task.colors, reference=task.answer) if no_return else None
        self.no_return_s = 0.0  # time spent deciding it

    @property
    def over(self) -> bool:
        return self.done or self.error is not None or len(self.steps) >= self.limit

    def _render(self, step: int) -> tuple[bytes | None, str | None, float]:
        if self.image_size is None:
            return None, None, 0.0
        tr = time.perf_counter()
        rgb = self.world.render(*self.image_size)
        if rgb is None:
            return None, None, time.perf_counter() - tr
        png = encode_png(rgb)
        path = self.image_sink(step, png) if self.image_sink else None
        return png, path, time.perf_counter() - tr

    def observe(self, with_image: bool = False) -> Observation:
        """What a planner sees before the next step; the image (PNG bytes) only ``with_image``."""
        step = len(self.steps) + 1
        png, path, t_render = self._render(step)
        self._image = (path, t_render)
        task, world = self.task, self.world
        return Observation(
            task_id=task.id, instruction=task.instruction, objects=self.objects, skills=self.skills,
            step=step, step_limit=self.limit, history=tuple(s.skill for s in self.steps),
            outcomes=tuple(s.outcome for s in self.steps if s.outcome is not None), state=world.state,
            check=world.check, image=png if with_image else None, image_path=path,
            verification=tuple(s.verified for s in self.steps if s.outcome is not None),
        )

    def record(self, skill: str, trace: dict | None = None, plan_s: float = 0.0,
               stats: StepStats | None = None) -> StepRecord:
        """Take ``skill`` as the next step: DONE ends the episode, any other skill is executed.
        ``stats``: what choosing it cost (none: nothing)."""
        path, t_render = self._image
        self._image = (None, 0.0)
        stats = stats if stats is not None else StepStats()
        if not isinstance(stats, StepStats):
            raise TypeError(f"a step's statistics are a quarc.planners.stats.StepStats, not {type(stats).__name__}")
        index = len(self.steps) + 1
        if skill == DONE:
            rec = StepRecord(index, DONE, None, trace or {}, plan_s, 0.0, t_render, path, stats=stats)
            self.done = True
        else:
            te = time.perf_counter()
            before = self.world.state
            if self.faults is not None:
                self.faults.step = index
            outcome = self.world.execute(skill)
            if self.faults is not None:
                more = self.faults.settle(outcome.effect)
                self.limit += more
                self.extra_steps += more
            rec = StepRecord(index, skill, outcome, trace or {}, plan_s, time.perf_counter() - te, t_render, path,
                             tuple(verify(skill, before, self.world.state, self.world.layout)), stats)
            self._follow_reachability(index, skill, before)
        self.steps.append(rec)
        return rec

    def _follow_reachability(self, index: int, skill: str, before) -> None:
        """Whether the goal is still reachable after step ``index``, within the judge's allowance
        (reference steps + extra steps, less the steps taken)."""
        if self.no_return is None:
            return
        t0 = time.perf_counter()
        budget = self.task.reference_steps + self.extra_steps - index
        self.no_return.after(index, skill, before, self.world.state, budget)
        self.no_return_s += time.perf_counter() - t0

    def fail(self, error: str, error_trace: str | None = None, kind: str | None = None) -> None:
        """End the episode with ``error`` as its first reason (a planner that raised); ``kind`` is
        its :data:`quarc.eval.rows.ErrorKind`."""
        self.error, self.error_trace, self.error_kind = error, error_trace, kind

    def verdict(self) -> Verdict:
        task, steps = self.task, self.steps
        v = judge(task, self.world.state, len(steps), done=self.done, goal=self.goal, layout=self.world.layout,
                  extra_steps=self.extra_steps)
        if self.error:
            v = Verdict(False, (self.error, *v.reasons), v.steps, v.reference_steps, v.achieved, v.notes)
        return v

    def finish(self, planner: str) -> Episode:
        """The final image (when rendering), the verdict, and the episode's record."""
        steps = self.steps
        final_image = steps[-1].image if steps and steps[-1].skill == DONE else None
        if self.image_size is not None and final_image is None:
            _, final_image, _ = self._render(len(steps) + 1)
        verdict = self.verdict()
        injected = [i.to_dict() for i in self.faults.injected] if self.faults is not None else None
        reach = self.no_return.to_row() if self.no_return is not None else {}
        return Episode(self.task, planner, steps, verdict, self.done, self.error, time.perf_counter() - self.t0,
                       self.error_trace, final_image, self.error_kind,
                       injected, self.perturbed, reach)


def run_episode(
    task: Task,
    planner: Planner,
    world=None,
    step_limit: int | None = None,
    extra_steps: int = EXTRA_STEPS,
    image_size: tuple[int, int] | None = None,
    image_sink=None,
    on_step=None,
    faults: FaultPlan | None = None,
    objects: list[str] | None = None,
    perturbed: list[dict] | None = None,
    no_return: bool = True,
) -> Episode:
    """Run ``planner`` on ``task`` in ``world`` (symbolic by default) and judge the result.

    The arguments are those of :class:`EpisodeLoop`. A planner that raises ends the episode;
    the error is recorded as its reason. Images go to planners that use them. ``on_step(record)``
    is called with each :class:`StepRecord` as soon as it is complete (to show a running episode).
    """
    loop = EpisodeLoop(task, world, step_limit, extra_steps, image_size, image_sink, faults, objects, perturbed,
                       no_return=no_return)
    planner.reset(task)
    while not loop.over:
        obs = loop.observe(with_image=planner.uses_image)
        ts = time.perf_counter()
        try:
            d = planner.act(obs)
        except Exception as e:  # a planner's failure is a recorded task failure, not a crash
            loop.fail(f"planner {planner.name!r} failed at step {obs.step}: {type(e).__name__}: {e}",
                      traceback.format_exc(limit=5), error_kind(e))
            break
        plan_s = time.perf_counter() - ts
        # the observation (with its PNG bytes: the run folder has them) is let go before the skill
        # runs: an episode waiting on its world or on the next call holds no past image
        del obs
        rec = loop.record(d.skill, d.trace, plan_s, d.stats)
        if on_step:
            on_step(rec)
    return loop.finish(planner.name)
