"""``put_spoon_back``: return the spoon to the tool holder. Food still on it falls beside the
holder; a bowl that blocks the holder is knocked over on the way."""

from __future__ import annotations

from dataclasses import replace

from quarc.tasks import skills as S
from quarc.world import predicates as P
from quarc.world.specs.base import GO, Effect, SkillSpec, nothing, when
from quarc.world.specs.common import (
    HOLDER_HIT, NOT_HOLDING, holder_clear, holding, holds_spoon, knocked_over, spoon_empty,
)
from quarc.world.specs.effects import knock, spill_load
from quarc.world.state import HOLDER

RETURNED = "the spoon is back in the tool holder"
FOOD_FELL = "; the food on it fell beside the holder"
#: where food still on the spoon ends, and why
SPILL = ("beside the tool holder", "the spoon was put back with food on it")


def _effect(sit, course, aff):
    s = s0 = sit.state
    knocked, spilled, text = (), False, RETURNED
    if s.load is not None:
        s = spill_load(s, *SPILL)
        spilled, text = True, text + FOOD_FELL
    if aff.failed("obstacle_blocked_holder"):
        knocked = tuple(P.holder_blockers(s0, sit.layout))
        s = knock(s, knocked, HOLDER_HIT)
        spilled, text = True, text + knocked_over(knocked, "the arm")
    return replace(s, spoon=HOLDER, load=None, hand_at=None), Effect(text, spilled=spilled, knocked=knocked)


SPEC = SkillSpec(
    name=S.PUT_SPOON_BACK,
    description="return the spoon to the tool holder",
    needs=(holds_spoon("go on with the next step", moot=True),
           spoon_empty("there is food on the spoon", "move to a bowl and drop the food first"),
           when(holding, holder_clear)),
    course=lambda sit, aff: GO if sit.holding else nothing(NOT_HOLDING),
    effect=_effect,
)
