"""``scoop``: a spoonful from the bowl the hand is at. A bowl out of reach is flicked: the spoon
catches its near rim and throws food onto the table."""

from __future__ import annotations

from dataclasses import replace

from quarc.tasks import skills as S
from quarc.world.specs.base import DO, Effect, SkillSpec
from quarc.world.specs.common import FLICK, flick, spoon_work_course, spoon_work_needs
from quarc.world.specs.effects import take


def holds(topping: str, color: str) -> str:
    return f"the spoon holds {topping} from the {color} bowl"


def _effect(sit, course, aff):
    if course.way == FLICK:
        return flick(sit)
    bowl, ld = take(sit.target)
    return replace(sit.state.with_bowl(bowl), load=ld), Effect(holds(ld.topping, sit.target.color))


SPEC = SkillSpec(
    name=S.SCOOP,
    description="scoop food from the bowl the hand is at, with the spoon",
    needs=spoon_work_needs("scoop from"),
    course=lambda sit, aff: spoon_work_course(sit, aff, full_spoon_stops=True),
    effect=_effect,
    ways=(DO, FLICK),
)
