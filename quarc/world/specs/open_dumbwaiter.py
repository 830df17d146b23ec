"""``open_dumbwaiter``: swing the dumbwaiter door open. A bowl in the door's sweep is knocked
over. Every attempt counts (a task that does not need the door fails on it)."""

from __future__ import annotations

from dataclasses import replace

from quarc.tasks import skills as S
from quarc.world import predicates as P
from quarc.world.specs.base import Effect, SkillSpec, Tally, when
from quarc.world.specs.common import door_clear, door_course, door_not_already, door_swung, hand_free, knocked_over
from quarc.world.specs.effects import knock


def _closed(sit) -> bool:
    return not sit.state.door_open


def _effect(sit, course, aff):
    text, cause = door_swung(True)
    knocked = tuple(P.door_blockers(sit.state, sit.layout))
    s = knock(sit.state, knocked, cause)
    return replace(s, door_open=True, hand_at=None), Effect(text + knocked_over(knocked), spilled=bool(knocked), knocked=knocked)


SPEC = SkillSpec(
    name=S.OPEN_DUMBWAITER,
    description="open the dumbwaiter door",
    needs=(door_not_already(True), when(_closed, hand_free), when(_closed, door_clear)),
    course=door_course(True),
    effect=_effect,
    tally=Tally.DOOR_OPEN,
)
