"""The oracle: breadth-first search of the symbolic model for a shortest feasible plan.

Only skills whose preconditions hold are expanded, so the plan never relies on an infeasible
skill. States that can no longer succeed (an unasked transfer, too many scoops, a door operation
or a dumbwaiter start the task does not need, food scooped from a bowl the goal does not draw
from) are pruned. In closed loop the oracle replans whenever the observed state differs from
the one its plan predicted.
"""

from __future__ import annotations

from collections import deque
from typing import NamedTuple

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
from quarc.world.state import HAND, WorldState


def dead_end(goal: Goal, s: WorldState, prune_load: bool = True) -> bool:
    """Whether ``s`` can no longer reach ``goal``. With ``prune_load`` also food on the spoon from
    a bowl the goal does not draw from: a pruning for the oracle's shortest plans, not a dead end
    (the food can go back into its own bowl), so the point-of-no-return check leaves it out."""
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
    if prune_load and s.load is not None and s.load.source not in sources:
        return True
    if not goal.uses_door and s.door_ops:
        return True
    if not goal.started and s.starts:
        return True
    if s.dumbwaiter is not None and s.dumbwaiter != goal.dumbwaiter:
        return True
    return False


def steps_left(goal: Goal, s: WorldState) -> int:
    """A lower bound on the skills (DONE included) any plan needs from ``s`` to ``goal``: a scoop
    and a drop for every spoonful still missing (less the scoop of a spoonful on the spoon that
    one of them can use), a grasp when the spoon is needed and not held, putting the goal's bowl
    into the dumbwaiter and starting it when still to do, and DONE. Moves are not counted."""
    got = s.scoops()
    missing = {key: max(0, goal.allowed(key)[0] - got.get(key, 0)) for key, _ in goal.scoops}
    n = 2 * sum(missing.values()) + 1
    ld = s.load
    if ld is not None and any(c and k[0] == ld.source and k[2] == ld.topping for k, c in missing.items()):
        n -= 1
    elif any(missing.values()) and s.spoon != HAND:
        n += 1
    if goal.dumbwaiter is not None and s.dumbwaiter != goal.dumbwaiter:
        n += 1
    if goal.started and not s.lift_started:
        n += 1
    return n


class SearchResult(NamedTuple):
    """What one search found: a plan (ending in DONE), or None with ``exhausted`` True when no
    plan within the budget exists and False when the cap on states stopped the search first."""

    plan: list[str] | None
    exhausted: bool
    states: int


#: The distinct states a search may hold before it gives up (``exhausted`` stays false).
MAX_STATES = 200_000


def search(
    start: WorldState,
    goal: Goal,
    colors,
    max_steps: int,
    layout: Layout = DEFAULT_LAYOUT,
    max_states: int = MAX_STATES,
) -> list[str] | None:
    """A shortest list of feasible skills, ending in DONE, that takes ``start`` to ``goal``."""
    return search_result(start, goal, colors, max_steps, layout, max_states).plan


#: The skills that work on the bowl the hand is at (what is worth doing right after a move).
_AT_HAND = frozenset({SCOOP, DROP_FOOD, PULL_BOWL_CLOSER, PUT_BOWL_INTO_DUMBWAITER})


def skills_of(colors) -> list[str]:
    """The skills the search expands (stirring never serves a goal, so it is left out)."""
    return [GRASP_SPOON] + [move_skill(c) for c in colors] + [
        SCOOP, DROP_FOOD, PUT_SPOON_BACK, PULL_BOWL_CLOSER, OPEN_DUMBWAITER,
        PUT_BOWL_INTO_DUMBWAITER, CLOSE_DUMBWAITER, START_DUMBWAITER,
    ]


def search_result(
    start: WorldState,
    goal: Goal,
    colors,
    max_steps: int,
    layout: Layout = DEFAULT_LAYOUT,
    max_states: int = MAX_STATES,
    prune_load: bool = True,
    after_move: bool = True,
    bound: bool = False,
) -> SearchResult:
    """:func:`search`, saying whether a failure is proved (every state within ``max_steps``
    expanded) or the cap of ``max_states`` distinct states was hit. ``prune_load``: see
    :func:`dead_end` (False: only states that truly cannot reach the goal are pruned).

    ``after_move=False`` expands, after a move, only the skills that use the bowl at hand: any
    other skill after a move leaves the state it leaves from the move's own start (a second move
    replaces the first; the spoon, the door and the dumbwaiter do not depend on where the hand
    is and send it away), which the breadth-first order has met one step earlier, so the same
    states are found in the same order, with less work. ``bound``: cut a state from which even
    :func:`steps_left` does not fit in the budget (sound: a failure is still proved)."""
    skills = skills_of(colors)
    at_hand = [k for k in skills if k in _AT_HAND]
    queue: deque[tuple[WorldState, tuple[str, ...]]] = deque([(start, ())])
    seen = {start.key()}
    while queue:
        s, plan = queue.popleft()
        if not effect_failures(goal, s):
            return SearchResult([*plan, DONE], True, len(seen))
        if len(plan) + 2 > max_steps:  # one more skill plus DONE would exceed the budget
            continue
        moved = bool(plan) and move_target(plan[-1]) is not None
        for skill in (at_hand if moved and not after_move else skills):
            if move_target(skill) is not None and s.hand_at == move_target(skill):
                continue  # moving to where the hand is does nothing
            aff = check(s, skill, layout, explain=False)
            if not aff:
                continue
            s2, _ = apply(s, skill, layout, aff)
            if dead_end(goal, s2, prune_load):
                continue
            if bound and len(plan) + 1 + steps_left(goal, s2) > max_steps:
                continue
            k = s2.key()
            if k in seen:
                continue
            seen.add(k)
            if len(seen) > max_states:
                return SearchResult(None, False, len(seen))
            queue.append((s2, (*plan, skill)))
    return SearchResult(None, True, len(seen))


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
