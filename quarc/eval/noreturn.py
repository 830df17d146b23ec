"""The point of no return: after each executed step, whether the goal can still be reached.

After every executed skill, :class:`NoReturn` asks the oracle's search
(:func:`quarc.planners.oracle.search_result`) in the symbolic model, from the state the world
reports (in MuJoCo: the state read off the physics, as the oracle planner plans there), whether
some plan of feasible skills reaches the task's goal within the judge's remaining allowance
(reference steps + extra steps, DONE included, less the steps taken). The first step after which
no such plan exists is the episode's ``unsolvable_from``: ``{"step", "skill", "bowl"}``.

Bounded: each search expands at most :data:`STATE_CAP` distinct states; a search stopped by the
cap decides nothing, and its step is listed in ``unsolvable_unknown`` (never taken for an answer).
Cheap: the plan a search found is kept, and a later step first tries it (or its remainder) on the
new state, as it tries the rest of the task's answer while the episode has followed it; a new
search runs only when none of these reaches the goal. Pruning is sound:
the state after the step is dead only if it cannot succeed any more (a planner spill, a transfer
the goal does not allow or one too many, an unasked door operation, start or dumbwaiter bowl);
the search also cuts a spoonful scooped from a bowl the goal does not draw from, which only
lengthens a plan (it must go back into its own bowl), so a plan exists without it if one does.
"""

from __future__ import annotations

from quarc.planners.oracle import dead_end, search_result, steps_left
from quarc.tasks.skills import DONE, DROP_FOOD, PULL_BOWL_CLOSER, PUT_BOWL_INTO_DUMBWAITER, SCOOP, STIR, move_target
from quarc.world.dynamics import apply
from quarc.world.goal import Goal
from quarc.world.judge import effect_failures
from quarc.world.layout import DEFAULT_LAYOUT, Layout
from quarc.world.preconditions import check
from quarc.world.state import WorldState

#: The skills that act on the bowl the hand is at (the bowl an ``unsolvable_from`` names for them).
AT_BOWL = frozenset({SCOOP, DROP_FOOD, STIR, PULL_BOWL_CLOSER, PUT_BOWL_INTO_DUMBWAITER})
#: Distinct states one search may expand before it gives up and answers "unknown".
STATE_CAP = 20_000


def unsolvable_text(u: dict | None) -> str:
    """``unsolvable after step 2: pull_bowl_closer at the yellow bowl`` ('' for None)."""
    if not u:
        return ""
    at = f" at the {u['bowl']} bowl" if u.get("bowl") and move_target(u["skill"]) is None else ""
    return f"unsolvable after step {u['step']}: {u['skill']}{at}"


def _still_works(plan: list[str], s: WorldState, goal: Goal, budget: int, layout: Layout) -> bool:
    """Whether ``plan`` (ending in DONE) reaches ``goal`` from ``s``: every skill feasible, within
    ``budget`` steps."""
    if not plan or plan[-1] != DONE or len(plan) > budget:
        return False
    for skill in plan[:-1]:
        aff = check(s, skill, layout, explain=False)
        if not aff:
            return False
        s, _ = apply(s, skill, layout, aff)
    return not effect_failures(goal, s)


class NoReturn:
    """Follows one episode: :meth:`after` is called with each executed step."""

    def __init__(self, goal: Goal, colors, layout: Layout = DEFAULT_LAYOUT, cap: int = STATE_CAP, reference=()):
        self.goal, self.colors, self.layout, self.cap = goal, tuple(colors), layout, cap
        self.reference = list(reference)  # the task's answer: tried first while the episode follows it
        self.history: list[str] = []
        self.plan: list[str] | None = None  # a plan known to reach the goal from the last state
        self.unsolvable_from: dict | None = None
        self.unknown: list[int] = []  # steps after which the search hit the cap
        self.searches = 0
        self.states = 0

    def after(self, index: int, skill: str, before: WorldState, state: WorldState, budget: int) -> None:
        """Step ``index`` executed ``skill`` in ``before`` and left ``state``; ``budget`` skills
        (DONE included) remain within the judge's allowance."""
        self.history.append(skill)
        if self.unsolvable_from is not None:
            return  # no plan reaches the goal from a state no plan reached
        verdict = self._reachable(skill, state, budget)
        if verdict is None:
            self.unknown.append(index)
        elif not verdict:
            bowl = move_target(skill) or (before.hand_at if skill in AT_BOWL else None)
            self.unsolvable_from = {"step": index, "skill": skill, "bowl": bowl}

    def _reachable(self, skill: str, s: WorldState, budget: int) -> bool | None:
        if budget < steps_left(self.goal, s) or dead_end(self.goal, s, prune_load=False):
            self.plan = None
            return False
        old = self.plan or []
        n = len(self.history)
        ref = self.reference[n:] if self.reference[:n] == self.history else None
        for cand in ((old[1:] if old and old[0] == skill else None), old, ref):
            if cand and _still_works(cand, s, self.goal, budget, self.layout):
                self.plan = cand
                return True
        self.searches += 1
        found = search_result(s, self.goal, self.colors, budget, self.layout, self.cap, after_move=False, bound=True)
        self.states += found.states
        self.plan = found.plan
        if found.plan is not None:
            return True
        return False if found.exhausted else None

    def to_row(self) -> dict:
        """The row's fields: ``unsolvable_from`` and ``unsolvable_unknown`` (each only when set)."""
        out: dict = {}
        if self.unsolvable_from is not None:
            out["unsolvable_from"] = dict(self.unsolvable_from)
        unknown = [i for i in self.unknown if self.unsolvable_from is None or i < self.unsolvable_from["step"]]
        if unknown:
            out["unsolvable_unknown"] = unknown
        return out
