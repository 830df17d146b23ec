"""``close_dumbwaiter``: swing the open dumbwaiter door shut. Every attempt counts."""

from __future__ import annotations

from dataclasses import replace

from quarc.tasks import skills as S
from quarc.world.specs.base import Effect, SkillSpec, Tally, when
from quarc.world.specs.common import door_course, door_not_already, door_swung, hand_free


def _effect(sit, course, aff):
    return replace(sit.state, door_open=False, hand_at=None), Effect(door_swung(False)[0])


SPEC = SkillSpec(
    name=S.CLOSE_DUMBWAITER,
    description="close the dumbwaiter door",
    needs=(door_not_already(False), when(lambda sit: sit.state.door_open, hand_free)),
    course=door_course(False),
    effect=_effect,
    tally=Tally.DOOR_CLOSE,
)
