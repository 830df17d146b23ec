"""``pull_bowl_closer``: with an empty gripper, bring the bowl the hand is at to the staging spot
in the middle of the table. A bowl already standing there is knocked over by the pulled one."""

from __future__ import annotations

import math
from dataclasses import replace

from quarc.tasks import skills as S
from quarc.world.affordance import Failure
from quarc.world.specs.base import DO, GO, Effect, Situation, SkillSpec
from quarc.world.specs.common import at_bowl, gripper_blocked, hand_free, in_reach, knocked_over
from quarc.world.faults import SHORT_PULL, short_pull_point
from quarc.world.specs.effects import knock


def pulled(color: str) -> tuple[str, str]:
    """The effect sentence of a pull, and the cause of a bowl the pulled one knocks over."""
    return f"the {color} bowl is in the middle of the table", f"the pulled {color} bowl ran into it"


def _staging_free(sit: Situation) -> Failure | None:
    t, lay = sit.target, sit.layout
    if t is None:
        return None
    others = [b.color for b in sit.state.table_bowls
              if b.color != t.color and lay.staging_distance(b.x, b.y) < lay.staging_clearance]
    if not others:
        return None
    return Failure(sit.skill, "staging_free", f"the {others[0]} bowl already stands in the middle of the table",
                   f"leave the {t.color} bowl where it is or move the {others[0]} bowl first", tuple(others),
                   remedy=None)


def stopped_short(color: str, x: float, y: float) -> str:
    return (f"the {color} bowl stopped short of the middle of the table, "
            f"{math.hypot(x, y):.2f} m from the robot; the hand is still at it")


def _effect(sit, course, aff):
    t, lay = sit.target, sit.layout
    if course.way == SHORT_PULL:
        x, y = short_pull_point(sit)
        return sit.state.with_bowl(replace(t, x=x, y=y)), Effect(stopped_short(t.color, x, y))
    text, cause = pulled(t.color)
    s = sit.state.with_bowl(replace(t, x=lay.staging_xy[0], y=lay.staging_xy[1]))
    blocked = aff.failed("staging_free")
    knocked = blocked.bowls if blocked else ()
    s = knock(s, knocked, cause)
    return s, Effect(text + knocked_over(knocked), spilled=bool(knocked), knocked=knocked)


SPEC = SkillSpec(
    name=S.PULL_BOWL_CLOSER,
    description="with an empty gripper, pull the bowl the hand is at to the middle of the table",
    needs=(hand_free, at_bowl("the bowl to pull"),
           in_reach(lambda sit: f"the {sit.target.color} bowl is out of the gripper's reach", lambda sit: "choose another bowl"),
           _staging_free),
    course=lambda sit, aff: gripper_blocked(sit, aff) or GO,
    effect=_effect,
    ways=(DO, SHORT_PULL),
)
