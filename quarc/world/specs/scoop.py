"""``scoop``: a spoonful from the bowl the hand is at. A bowl out of reach is flicked: the spoon
catches its near rim and throws food onto the table."""

from __future__ import annotations

from dataclasses import replace

from quarc.tasks import skills as S
from quarc.world.specs.base import DO, Effect, SkillSpec
from quarc.world.specs.common import FLICK, flick, spoon_work_course, spoon_work_needs
from quarc.world.faults import EMPTY_SCOOP, SHORT_SCOOP
from quarc.world.specs.effects import scoop_yield, take


def holds(topping: str, color: str) -> str:
    return f"the spoon holds {topping} from the {color} bowl"


def came_up_short(balls: int, topping: str, color: str) -> str:
    return f"the spoon came up short: it holds only {balls} balls of {topping} from the {color} bowl; the rest fell back in"


def came_up_empty(color: str) -> str:
    return f"the spoon came up empty from the {color} bowl: it holds 0 balls; the food fell back into the bowl"


def short_share(balls: int) -> int:
    """How many balls a short scoop keeps of a full one of ``balls``."""
    return max(1, balls // 2)


def _effect(sit, course, aff):
    if course.way == FLICK:
        return flick(sit)
    t = sit.target
    if course.way == EMPTY_SCOOP:
        return sit.state, Effect(came_up_empty(t.color))
    unstruck = False
    if course.way == SHORT_SCOOP:
        full = scoop_yield(t.amount_of(t.main_topping))
        if short_share(full) < full:
            bowl, ld = take(t, short_share(full))
            return replace(sit.state.with_bowl(bowl), load=ld), Effect(came_up_short(ld.balls, ld.topping, t.color))
        unstruck = True  # a spoonful of one ball cannot come up short: the scoop goes as intended, no fault struck
    bowl, ld = take(sit.target)
    return replace(sit.state.with_bowl(bowl), load=ld), Effect(holds(ld.topping, sit.target.color), unstruck=unstruck)


SPEC = SkillSpec(
    name=S.SCOOP,
    description="scoop food from the bowl the hand is at, with the spoon",
    needs=spoon_work_needs("scoop from"),
    course=lambda sit, aff: spoon_work_course(sit, aff, full_spoon_stops=True),
    effect=_effect,
    ways=(DO, FLICK, SHORT_SCOOP, EMPTY_SCOOP),
)
