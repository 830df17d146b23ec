"""Preconditions of each skill, built from the predicates, with structured feedback.

``check(state, skill)`` returns an :class:`Affordance`; each :class:`Failure` names the skill,
the predicate that failed, why, and what would fix it. Its ``str`` is the feedback sentence the
affordance-guided planner puts into its next prompt.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from quarc.world import predicates as P
from quarc.world import skills as S
from quarc.world.layout import DEFAULT_LAYOUT, Layout
from quarc.world.state import WorldState


@dataclass(frozen=True)
class Failure:
    skill: str
    predicate: str  # one of predicates.PREDICATES, or "bowl_exists", "bowl_has_food", "staging_free", "skill"
    reason: str
    fix: str
    bowls: tuple[str, ...] = ()  # bowls involved (the blocker, the far bowl, ...)

    def __str__(self) -> str:
        return f"Cannot do {self.skill} because {self.reason}; {self.fix}."

    def to_dict(self) -> dict:
        return {"skill": self.skill, "predicate": self.predicate, "reason": self.reason,
                "fix": self.fix, "bowls": list(self.bowls), "message": str(self)}


@dataclass(frozen=True)
class Affordance:
    skill: str
    failures: tuple[Failure, ...] = ()

    @property
    def feasible(self) -> bool:
        return not self.failures

    def __bool__(self) -> bool:
        return self.feasible

    @property
    def feedback(self) -> str:
        return " ".join(str(f) for f in self.failures)

    def to_dict(self) -> dict:
        return {"skill": self.skill, "feasible": self.feasible, "failures": [f.to_dict() for f in self.failures]}


def _dist(b) -> float:
    return math.hypot(b.x, b.y)


def _no_spoon(skill: str) -> Failure:
    return Failure(skill, "spoon_on_hand", "the gripper is not holding the spoon", "grasp the spoon first")


def _holding_spoon(skill: str) -> Failure:
    return Failure(skill, "spoon_on_hand", "the gripper is holding the spoon", "put the spoon back first")


def _not_at_bowl(skill: str, what: str) -> Failure:
    return Failure(skill, "close_to_target", "the hand is not at a bowl", f"move to {what} first")


def _holder(s: WorldState, skill: str, layout: Layout) -> list[Failure]:
    blockers = P.holder_blockers(s, layout)
    if not blockers:
        return []
    c = blockers[0]
    return [Failure(skill, "obstacle_blocked_holder",
                    f"the {c} bowl stands in the way of the tool holder",
                    f"move to the {c} bowl and pull it closer to the middle of the table first", tuple(blockers))]


def check(s: WorldState, skill: str, layout: Layout = DEFAULT_LAYOUT) -> Affordance:
    """Evaluate the preconditions of ``skill`` (a canonical skill name) in state ``s``."""
    f: list[Failure] = []
    hold = P.spoon_on_hand(s)
    food = P.food_on_hand(s)
    tgt = P.target(s)
    color = S.move_target(skill)

    if color is not None:
        b = s.bowl(color)
        if b is None:
            f.append(Failure(skill, "bowl_exists", f"there is no {color} bowl on the table", "choose a bowl from the object list"))
        elif b.in_dumbwaiter:
            f.append(Failure(skill, "bowl_exists", f"the {color} bowl is inside the dumbwaiter", "choose a bowl on the table", (color,)))
        elif b.knocked:
            f.append(Failure(skill, "bowl_exists", f"the {color} bowl has been knocked over", "choose another bowl", (color,)))
        elif not layout.reachable(skill, b.x, b.y):
            f.append(Failure(skill, "reachable", f"the {color} bowl is out of the arm's reach ({_dist(b):.2f} m away)",
                             "choose another bowl", (color,)))
    elif skill == S.GRASP_SPOON:
        if hold:
            f.append(Failure(skill, "spoon_on_hand", "the spoon is already in the gripper", "go on with the next step"))
        else:
            f += _holder(s, skill, layout)
    elif skill == S.PUT_SPOON_BACK:
        if not hold:
            f.append(Failure(skill, "spoon_on_hand", "the gripper is not holding the spoon", "go on with the next step"))
        else:
            if food:
                f.append(Failure(skill, "food_on_hand", "there is food on the spoon",
                                 "move to a bowl and drop the food first"))
            f += _holder(s, skill, layout)
    elif skill in (S.SCOOP, S.STIR):
        verb = "scoop from" if skill == S.SCOOP else "stir"
        if not hold:
            f.append(_no_spoon(skill))
        elif food:
            f.append(Failure(skill, "food_on_hand", "the spoon already holds food", "drop it into a bowl first"))
        if tgt is None:
            f.append(_not_at_bowl(skill, f"the bowl to {verb}"))
        else:
            if not layout.reachable(skill, tgt.x, tgt.y):
                steps = "put the spoon back, then move to" if hold else "move to"
                f.append(Failure(skill, "reachable",
                                 f"the {tgt.color} bowl is too far to {verb} ({_dist(tgt):.2f} m away)",
                                 f"{steps} the {tgt.color} bowl and pull it closer first", (tgt.color,)))
            if not tgt.has_food:
                f.append(Failure(skill, "bowl_has_food", f"the {tgt.color} bowl is empty", "choose a bowl with food", (tgt.color,)))
    elif skill == S.DROP_FOOD:
        if not hold:
            f.append(_no_spoon(skill))
        elif not food:
            f.append(Failure(skill, "food_on_hand", "the spoon is empty", "scoop food first"))
        if tgt is None:
            f.append(_not_at_bowl(skill, "the bowl that should get the food"))
        elif not layout.reachable(skill, tgt.x, tgt.y):
            f.append(Failure(skill, "reachable", f"the {tgt.color} bowl is too far to drop food into ({_dist(tgt):.2f} m away)",
                             f"pull the {tgt.color} bowl closer (with an empty gripper) first", (tgt.color,)))
    elif skill == S.PULL_BOWL_CLOSER:
        if hold:
            f.append(_holding_spoon(skill))
        if tgt is None:
            f.append(_not_at_bowl(skill, "the bowl to pull"))
        else:
            if not layout.reachable(skill, tgt.x, tgt.y):
                f.append(Failure(skill, "reachable", f"the {tgt.color} bowl is out of the gripper's reach", "choose another bowl", (tgt.color,)))
            others = [b.color for b in s.table_bowls
                      if b.color != tgt.color and layout.staging_distance(b.x, b.y) < layout.staging_clearance]
            if others:
                f.append(Failure(skill, "staging_free", f"the {others[0]} bowl already stands in the middle of the table",
                                 f"leave the {tgt.color} bowl where it is or move the {others[0]} bowl first", tuple(others)))
    elif skill == S.OPEN_DUMBWAITER:
        if s.door_open:
            f.append(Failure(skill, "dumbwaiter_opened", "the dumbwaiter door is already open", "go on with the next step"))
        else:
            if hold:
                f.append(_holding_spoon(skill))
            blockers = P.door_blockers(s, layout)
            if blockers:
                c = blockers[0]
                f.append(Failure(skill, "obstacle_blocked_dumbwaiter", f"the {c} bowl stands in the way of the dumbwaiter door",
                                 f"move to the {c} bowl and pull it closer to the middle of the table first", tuple(blockers)))
    elif skill == S.CLOSE_DUMBWAITER:
        if not s.door_open:
            f.append(Failure(skill, "dumbwaiter_opened", "the dumbwaiter door is already closed", "go on with the next step"))
        elif hold:
            f.append(_holding_spoon(skill))
    elif skill == S.PUT_BOWL_INTO_DUMBWAITER:
        if hold:
            f.append(_holding_spoon(skill))
        if tgt is None:
            f.append(_not_at_bowl(skill, "the bowl to put into the dumbwaiter"))
        elif not layout.reachable(skill, tgt.x, tgt.y):
            f.append(Failure(skill, "reachable", f"the {tgt.color} bowl is out of the gripper's reach", "pull it closer first", (tgt.color,)))
        if s.lift_started:
            f.append(Failure(skill, "dumbwaiter_opened", "the dumbwaiter has already gone up", "stop here"))
        elif s.dumbwaiter is not None:
            f.append(Failure(skill, "dumbwaiter_opened", f"the dumbwaiter already holds the {s.dumbwaiter} bowl", "start the dumbwaiter"))
        elif not s.door_open:
            f.append(Failure(skill, "dumbwaiter_opened", "the dumbwaiter door is closed", "open the dumbwaiter first"))
    elif skill == S.START_DUMBWAITER:
        if s.lift_started:
            f.append(Failure(skill, "dumbwaiter_opened", "the dumbwaiter has already been started", "go on with the next step"))
    elif skill == S.DONE:
        pass
    else:
        f.append(Failure(skill, "skill", f"{skill!r} is not a skill", "choose a skill from the skill set"))
    return Affordance(skill, tuple(f))
