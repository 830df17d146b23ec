"""``put_bowl_into_dumbwaiter``: with an empty gripper, carry the bowl the hand is at into the
open dumbwaiter. Carried against the closed door, the bowl hits it and tips over."""

from __future__ import annotations

from dataclasses import replace

from quarc.tasks import skills as S
from quarc.world.affordance import FINAL, Failure
from quarc.world.specs.base import DO, Course, Effect, Situation, SkillSpec, nothing
from quarc.world.specs.common import at_bowl, gripper_blocked, hand_free, in_reach
from quarc.world.specs.effects import knock

CLOSED_DOOR = "closed door"  # the door is closed: the carried bowl runs into it
#: the cause of a bowl carried into the closed door
INTO_DOOR = "it was carried into the closed dumbwaiter door"
GONE_UP = "the dumbwaiter has already gone up"


def tipped_over(color: str) -> str:
    return f"the {color} bowl hit the closed door and tipped over"


def inside(color: str) -> str:
    return f"the {color} bowl is in the dumbwaiter"


def holds_already(color: str) -> str:
    return f"the dumbwaiter already holds the {color} bowl"


def _ready(sit: Situation) -> Failure | None:
    s = sit.state
    if s.lift_started:
        return Failure(sit.skill, "dumbwaiter_opened", GONE_UP, f"{FINAL}: stop here", final=True)
    if s.dumbwaiter is not None:
        return Failure(sit.skill, "dumbwaiter_opened", holds_already(s.dumbwaiter), f"{FINAL}: start the dumbwaiter",
                       (s.dumbwaiter,), final=True)
    if not s.door_open:
        return Failure(sit.skill, "dumbwaiter_opened", "the dumbwaiter door is closed", "open the dumbwaiter first",
                       remedy=(S.OPEN_DUMBWAITER,))
    return None


def _course(sit, aff) -> Course:
    s = sit.state
    stop = gripper_blocked(sit, aff)
    if stop is not None:
        return stop
    if s.lift_started:
        return nothing(GONE_UP)
    if s.dumbwaiter is not None:
        return nothing(holds_already(s.dumbwaiter))
    if not s.door_open:
        return Course(CLOSED_DOOR)
    return Course()


def _effect(sit, course, aff):
    s, c = sit.state, sit.target.color
    if course.way == CLOSED_DOOR:
        return knock(s, (c,), INTO_DOOR), Effect(tipped_over(c), spilled=True, knocked=(c,))
    s = replace(s.with_bowl(replace(sit.target, in_dumbwaiter=True)), dumbwaiter=c, hand_at=None)
    return s, Effect(inside(c))


SPEC = SkillSpec(
    name=S.PUT_BOWL_INTO_DUMBWAITER,
    description="with an empty gripper, put the bowl the hand is at into the dumbwaiter",
    needs=(hand_free, at_bowl("the bowl to put into the dumbwaiter"),
           in_reach(lambda sit: f"the {sit.target.color} bowl is out of the gripper's reach", lambda sit: "pull it closer first",
                    lambda sit: (S.PULL_BOWL_CLOSER,)),
           _ready),
    course=_course,
    effect=_effect,
    ways=(DO, CLOSED_DOOR),
)
