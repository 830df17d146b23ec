"""The oracle: breadth-first search of the symbolic model for a shortest feasible plan.

Only skills whose preconditions hold are expanded, so the plan never relies on an infeasible
skill. States that can no longer succeed (an unasked transfer, too many scoops, a door operation
or a dumbwaiter start the task does not need, food scooped from a bowl the goal does not draw
from) are pruned. In closed loop the oracle replans whenever the observed state differs from
the one its plan predicted.
"""

from __future__ import annotations

from collections import deque

from quarc.planners.base import Decision, Observation, Planner
from quarc.planners.options import OracleOptions
from quarc.tasks.model import Task
from quarc.world.dynamics import apply
from quarc.world.goal import Goal, goal_for
from quarc.world.judge import EXTRA_STEPS, effect_failures
from quarc.world.layout import DEFAULT_LAYOUT, Layout
from quarc.world.preconditions import check
from quarc.tasks.skills import (
    CLOSE_DUMBWAITER, DONE, DROP_FOOD, GRASP_SPOON, OPEN_DUMBWAITER, PULL_BOWL_CLOSER,
    PUT_BOWL_INTO_DUMBWAITER, PUT_SPOON_BACK, SCOOP, START_DUMBWAITER, STIR, move_skill, move_target,
)
from quarc.world.state import WorldState


def _dead(goal: Goal, s: WorldState) -> bool:
    if s.planner_spills:
        return True
    want = goal.scoop_map
    got = s.scoops()
    for key, c in got.items():
        if key not in want:
            return True
        hi = goal.allowed(key)[1]
        if hi is not None and c > hi:
            return True
    sources = {k[0] for k in want}
    if s.load is not None and s.load.source not in sources:
        return True
    if not goal.uses_door and s.door_ops:
        return True
    if not goal.started and s.starts:
        return True
    if s.dumbwaiter is not None and s.dumbwaiter != goal.dumbwaiter:
        return True
    return False


def search(
    start: WorldState,
    goal: Goal,
    colors,
    max_steps: int,
    layout: Layout = DEFAULT_LAYOUT,
    max_states: int = 200_000,
) -> list[str] | None:
    """A shortest list of feasible skills, ending in DONE, that takes ``start`` to ``goal``."""
    skills = [GRASP_SPOON] + [move_skill(c) for c in colors] + [
        SCOOP, DROP_FOOD, PUT_SPOON_BACK, PULL_BOWL_CLOSER, OPEN_DUMBWAITER,
        PUT_BOWL_INTO_DUMBWAITER, CLOSE_DUMBWAITER, START_DUMBWAITER, STIR,
    ]
    queue: deque[tuple[WorldState, tuple[str, ...]]] = deque([(start, ())])
    seen = {start.key()}
    while queue:
        s, plan = queue.popleft()
        if not effect_failures(goal, s):
            return [*plan, DONE]
        if len(plan) + 2 > max_steps:  # one more skill plus DONE would exceed the budget
            continue
        for skill in skills:
            if skill == STIR or (move_target(skill) is not None and s.hand_at == move_target(skill)):
                continue  # stirring never serves a goal; moving to where the hand is does nothing
            aff = check(s, skill, layout)
            if not aff:
                continue
            s2, _ = apply(s, skill, layout, aff)
            if _dead(goal, s2):
                continue
            k = s2.key()
            if k in seen:
                continue
            seen.add(k)
            if len(seen) > max_states:
                return None
            queue.append((s2, (*plan, skill)))
    return None


class OraclePlanner(Planner):
    """Privileged planner: reads the world state and the goal derived from the reference."""

    name = "oracle"
    option_schema = OracleOptions

    def __init__(self, layout: Layout = DEFAULT_LAYOUT, extra_steps: int = EXTRA_STEPS):
        self.layout = layout
        self.extra_steps = extra_steps

    def reset(self, task: Task) -> None:
        super().reset(task)
        self.goal = goal_for(task, self.layout)
        self._plan: list[str] = []
        self._expect = None
        self.searches = 0

    def act(self, obs: Observation) -> Decision:
        replanned = False
        if not self._plan or obs.state.key() != self._expect:
            budget = obs.step_limit - obs.step + 1
            self.searches += 1
            self._plan = search(obs.state, self.goal, self.task.colors, budget, self.layout) or []
            replanned = True
            if not self._plan:
                return Decision(DONE, {"source": "oracle", "note": "no feasible plan reaches the goal within the step limit"})
        skill = self._plan.pop(0)
        self._expect = apply(obs.state, skill, self.layout)[0].key() if skill != DONE else None
        return Decision(skill, {"source": "oracle", "replanned": replanned, "remaining": list(self._plan)})
