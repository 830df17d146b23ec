"""``start_dumbwaiter``: press the call button; the dumbwaiter goes up, with whatever it holds.
Every start counts."""

from __future__ import annotations

from dataclasses import replace

from quarc.tasks import skills as S
from quarc.world.affordance import Failure
from quarc.world.specs.base import GO, Effect, SkillSpec, Tally, nothing

STARTED = "the dumbwaiter has already been started"


def went_up(dumbwaiter: str | None) -> str:
    return f"the dumbwaiter went up {f'with the {dumbwaiter} bowl' if dumbwaiter else 'empty'}"


def _not_started(sit) -> Failure | None:
    if not sit.state.lift_started:
        return None
    return Failure(sit.skill, "dumbwaiter_opened", STARTED, "go on with the next step", moot=True)


def _effect(sit, course, aff):
    s = sit.state
    return replace(s, lift_started=True, hand_at=None), Effect(went_up(s.dumbwaiter))


SPEC = SkillSpec(
    name=S.START_DUMBWAITER,
    description="send the dumbwaiter up",
    needs=(_not_started,),
    course=lambda sit, aff: nothing(STARTED) if sit.state.lift_started else GO,
    effect=_effect,
    tally=Tally.START,
)
