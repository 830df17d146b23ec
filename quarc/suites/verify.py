"""The checks a generated task must pass before it joins a suite (:mod:`quarc.suites.generator`),
and :func:`judged`, the judge's verdict on a plan in the symbolic world, which they and the
variant checks (:mod:`quarc.suites.variant_checks`) ask of every reference and wrong plan."""

from __future__ import annotations

import math

from quarc.planners.oracle import search
from quarc.tasks.model import Task
from quarc.tasks.skills import DONE, normalise_plan
from quarc.world.amounts import budget_problem
from quarc.world.dynamics import apply
from quarc.world.goal import goal_for, named_scoops
from quarc.world.judge import Verdict, judge
from quarc.world.layout import DEFAULT_LAYOUT, Layout
from quarc.world.state import initial_state


class Reject(Exception):
    """A sample that does not meet the category's checks; the generator draws again."""


#: The Panda's hand, pointing down, cannot take the near rim of a bowl whose centre is closer than
#: 0.361 m to the robot's base (IK along the ``pull_bowl_closer`` / ``put_bowl_into_dumbwaiter``
#: paths, measured at five bearings; docs/WORLD.md). The symbolic world keeps v1's reach, which
#: allows closer bowls; generated references only pull or lift bowls that the arm can take.
MIN_HANDLED_RADIUS = 0.37


def judged(task: Task, plan) -> Verdict:
    """The judge's verdict on ``plan`` executed in the symbolic world, as ``quarc replay --sim
    symbolic`` gives it (:func:`quarc.eval.replay.replay`, the layer above): the same reading of
    the plan (:func:`~quarc.tasks.skills.normalise_plan`), one step per skill with DONE the last,
    on the default layout; tests/test_suites.py checks the two agree on every reference and
    wrong plan."""
    steps, _ = normalise_plan(plan, task.colors)
    s = initial_state(task)
    for skill in steps[:-1]:
        s, _ = apply(s, skill, DEFAULT_LAYOUT)
    return judge(task, s, len(steps), done=True, goal=goal_for(task), layout=DEFAULT_LAYOUT)


def handled_too_close(task: Task) -> str | None:
    """Where the reference pulls or lifts a bowl closer to the base than the arm can take it."""
    s = initial_state(task)
    for skill in task.answer:
        if skill == DONE:
            break
        if skill in ("pull_bowl_closer", "put_bowl_into_dumbwaiter"):
            b = s.bowl(s.hand_at) if s.hand_at else None
            if b is not None and math.hypot(b.x, b.y) < MIN_HANDLED_RADIUS:
                return f"{skill} at the {b.color} bowl, {math.hypot(b.x, b.y):.3f} m from the base"
        s, _ = apply(s, skill)
    return None


def verify(task: Task, wrong: list[list[str]], layout: Layout = DEFAULT_LAYOUT, orders: dict | None = None) -> None:
    """Raise :class:`Reject` unless ``task`` is usable: its reference succeeds, the oracle needs
    no more steps, every plan of ``wrong`` fails, the arm can take every bowl it handles, the
    instruction's count matches the answer, and its amount words admit no reading that the step
    budget cannot fit (:func:`quarc.world.amounts.budget_problem`).

    ``orders`` (``{(source, target, topping): scoops}``, the compositional tier's tasks of several
    orders): the scoops the instruction asks for, which the reference must make exactly, in
    place of the single count read from the words."""
    ref = judged(task, task.answer)
    if not ref.success:
        raise Reject(f"reference fails: {ref.reasons}")
    close = handled_too_close(task)
    if close:
        raise Reject(f"the arm cannot take that bowl: {close}")
    goal = goal_for(task, layout)
    plan = search(initial_state(task), goal, task.colors, task.reference_steps, layout)
    if plan is None or len(plan) > task.reference_steps:
        raise Reject("oracle cannot match the reference")
    for mistake in wrong:
        if judged(task, mistake).success:
            raise Reject(f"a wrong plan succeeds: {mistake}")
    if orders is not None:
        if goal.scoop_map != orders:
            raise Reject(f"the reference makes {goal.scoop_map}, the instruction asks for {orders}")
    else:
        n = named_scoops(task.instruction)
        got = sum(n_ for _, n_ in goal.scoops)
        if n is not None and n != got:
            raise Reject("the instruction's count does not match the answer")
    unfair = budget_problem(task)
    if unfair:
        raise Reject(unfair)
