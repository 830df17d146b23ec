"""``move_to_<color>_bowl``: bring the hand to a bowl on the table, within the arm's reach."""

from __future__ import annotations

import math
from dataclasses import replace

from quarc.tasks import skills as S
from quarc.world.affordance import FINAL, Failure
from quarc.world.specs.base import GO, Effect, Situation, SkillSpec, nothing


def _bowl_there(sit: Situation) -> Failure | None:
    color = S.move_target(sit.skill)
    b = sit.state.bowl(color)
    if b is None:
        return Failure(sit.skill, "bowl_exists", f"there is no {color} bowl on the table", f"{FINAL}: choose a bowl from the object list", final=True)
    if b.in_dumbwaiter:
        return Failure(sit.skill, "bowl_exists", f"the {color} bowl is inside the dumbwaiter", f"{FINAL}: choose a bowl on the table", (color,), final=True)
    if b.knocked:
        return Failure(sit.skill, "bowl_exists", f"the {color} bowl has been knocked over", f"{FINAL}: choose another bowl", (color,), final=True)
    if not sit.layout.reachable(sit.skill, b.x, b.y):
        return Failure(sit.skill, "reachable", f"the {color} bowl is out of the arm's reach ({math.hypot(b.x, b.y):.2f} m away)",
                       f"{FINAL}: choose another bowl", (color,), final=True)
    return None


def arrived(color: str) -> str:
    return f"the hand is at the {color} bowl"


def _effect(sit, course, aff):
    color = S.move_target(sit.skill)
    return replace(sit.state, hand_at=color), Effect(arrived(color))


SPEC = SkillSpec(
    name=S.MOVE_TO_BOWL,
    description="move the hand to that bowl, before scooping, dropping, stirring or pulling",
    needs=(_bowl_there,),
    course=lambda sit, aff: nothing(aff.failures[0].reason) if aff.failures else GO,
    effect=_effect,
)
