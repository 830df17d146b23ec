"""``grasp_spoon``: take the spoon out of the tool holder. Past a bowl that blocks the holder the
arm knocks it over, then completes the grasp."""

from __future__ import annotations

from dataclasses import replace

from quarc.tasks import skills as S
from quarc.world import predicates as P
from quarc.world.affordance import Failure
from quarc.world.specs.base import DO, GO, Effect, Situation, SkillSpec, nothing, when
from quarc.world.specs.common import HOLDER_HIT, holder_clear, knocked_over, not_holding
from quarc.world.faults import SLIP
from quarc.world.specs.effects import knock
from quarc.world.state import HAND

ALREADY = "the spoon is already in the gripper"
GRASPED = "the spoon is in the gripper"
SLIPPED = "the spoon slipped out of the gripper and is still in the tool holder; the gripper is empty"


def _in_holder(sit: Situation) -> Failure | None:
    return Failure(sit.skill, "spoon_on_hand", ALREADY, "go on with the next step", moot=True) if sit.holding else None


def _effect(sit, course, aff):
    s, knocked = sit.state, ()
    if course.way == SLIP:  # struck only when feasible: nothing in the way
        return replace(s, hand_at=None), Effect(SLIPPED)
    if aff.failed("obstacle_blocked_holder"):
        knocked = tuple(P.holder_blockers(s, sit.layout))
        s = knock(s, knocked, HOLDER_HIT)
    s = replace(s, spoon=HAND, hand_at=None)
    return s, Effect(GRASPED + knocked_over(knocked, "the arm"), spilled=bool(knocked), knocked=knocked)


SPEC = SkillSpec(
    name=S.GRASP_SPOON,
    description="take the spoon out of the tool holder; the gripper must be empty",
    needs=(_in_holder, when(not_holding, holder_clear)),
    course=lambda sit, aff: nothing(ALREADY) if sit.holding else GO,
    effect=_effect,
    ways=(DO, SLIP),
)
