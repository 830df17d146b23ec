"""``stir``: stir the food in the bowl the hand is at; food on the spoon is stirred into it. A
bowl out of reach is flicked, as by a scoop."""

from __future__ import annotations

from quarc.tasks import skills as S
from quarc.world.specs.base import DO, Effect, SkillSpec
from quarc.world.specs.common import FLICK, flick, spoon_work_course, spoon_work_needs
from quarc.world.specs.effects import deliver


def stirred(color: str, with_food: bool) -> str:
    return f"the food on the spoon was stirred into the {color} bowl" if with_food else f"the {color} bowl is stirred"


def _effect(sit, course, aff):
    if course.way == FLICK:
        return flick(sit)
    t, s = sit.target, sit.state
    if s.load is not None:
        return deliver(s, t), Effect(stirred(t.color, True))
    return s, Effect(stirred(t.color, False))


SPEC = SkillSpec(
    name=S.STIR,
    description="stir the food in the bowl the hand is at",
    needs=spoon_work_needs("stir"),
    course=lambda sit, aff: spoon_work_course(sit, aff, full_spoon_stops=False),
    effect=_effect,
    ways=(DO, FLICK),
)
