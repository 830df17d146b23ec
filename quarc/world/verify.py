"""Verification of an executed skill: did it have its intended effect?

The paper's affordance module checks a skill's preconditions before it runs; :func:`verify`
checks, with the same predicates, its postcondition afterwards, on the state observed before and
after: a scoop leaves food on the spoon, a drop puts nothing on the table, a pull leaves the bowl
on the staging spot, a grasp leaves the spoon in the gripper. It returns what is wrong, in the
words a planner is given ("the spoon holds 0 balls", "3 balls of mung beans fell on the table"),
empty when the skill did what it should (or has no postcondition checked here).
"""

from __future__ import annotations

from quarc.tasks import skills as S
from quarc.world import predicates as P
from quarc.world.layout import DEFAULT_LAYOUT, Layout
from quarc.world.state import WorldState


def verify(skill: str, before: WorldState, after: WorldState, layout: Layout = DEFAULT_LAYOUT) -> list[str]:
    k = S.kind(skill)
    out: list[str] = []
    if k == S.SCOOP and P.spoon_on_hand(after) and not P.food_on_hand(after):
        out.append("the spoon holds 0 balls")
    if k == S.GRASP_SPOON and not P.spoon_on_hand(after):
        out.append("the gripper is not holding the spoon")
    if k == S.PULL_BOWL_CLOSER and after.hand_at is not None:
        b = after.bowl(after.hand_at)
        if b is not None and b.on_table and not b.knocked and layout.staging_distance(b.x, b.y) > layout.staging_clearance / 2:
            out.append(f"the {b.color} bowl is not in the middle of the table")
    for sp in after.spills[len(before.spills):]:
        out.append(f"{sp.what}{FELL}{sp.where}")
    return out


FELL = " fell "  # in the sentences of food that left the bowls: it cannot be put back


def failures(found) -> list[str]:
    """Of what :func:`verify` found, what the skill failed to do (a repeat or repair can fix it;
    food that fell cannot be put back)."""
    return [f for f in found if FELL not in f]
