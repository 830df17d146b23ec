"""``drop_food``: tip the food on the spoon into the bowl the hand is at. Away from every bowl
the food falls onto the table; a bowl out of reach gets it short of its rim."""

from __future__ import annotations

from dataclasses import replace

from quarc.tasks import skills as S
from quarc.world.affordance import ANY_MOVE, Failure
from quarc.world.specs.base import DO, Course, Effect, Situation, SkillSpec, nothing, when
from quarc.world.specs.common import at_bowl, holding, holds_spoon, in_reach
from quarc.world.faults import PART_MISS
from quarc.world.specs.effects import deliver, spill_load
from quarc.world.state import INJECTED, Load, Spill

SHORT = "short"  # the bowl is out of reach: the food lands short of it
NO_BOWL = "no bowl"  # the hand is at no bowl: the food falls onto whatever is below
#: where food dropped away from every bowl lands, and why
NO_BOWL_SPILL = ("on the table", "food was dropped where there is no bowl")
FELL = "the food fell onto the table"


def short_spill(color: str) -> tuple[str, str]:
    return f"short of the {color} bowl", f"the {color} bowl was too far"


def landed_short(color: str) -> str:
    return f"the food landed short of the {color} bowl"


def dropped(topping: str, source: str, color: str) -> str:
    return f"{topping} from the {source} bowl dropped into the {color} bowl"


def missed_share(balls: int) -> int:
    """How many balls of a load of ``balls`` a partly missed drop puts on the table."""
    return balls // 2


def miss_spill(color: str) -> tuple[str, str]:
    """Where the balls of a partly missed drop land, and the (injected) cause."""
    return f"on the table beside the {color} bowl", f"{INJECTED}: the drop partly missed the {color} bowl"


def partly_missed(topping: str, source: str, color: str, missed: int) -> str:
    return f"{dropped(topping, source, color)}, but {missed} balls fell on the table beside it"


def _loaded(sit: Situation) -> Failure | None:
    if sit.loaded:
        return None
    return Failure(sit.skill, "food_on_hand", "the spoon is empty", "scoop food first", remedy=(ANY_MOVE, S.SCOOP))


def _course(sit, aff) -> Course:
    if not sit.holding or sit.state.load is None:
        return nothing("there is no food on the spoon")
    if sit.target is None:
        return Course(NO_BOWL)
    if aff.failed("reachable"):
        return Course(SHORT)
    return Course()


def _effect(sit, course, aff):
    s, t = sit.state, sit.target
    if course.way == NO_BOWL:
        return spill_load(s, *NO_BOWL_SPILL), Effect(FELL, spilled=True)
    if course.way == SHORT:
        return spill_load(s, *short_spill(t.color)), Effect(landed_short(t.color), spilled=True)
    ld = s.load
    if course.way == PART_MISS:
        miss = missed_share(ld.balls)
        s = replace(s, load=Load(ld.source, ld.topping, ld.balls - miss),
                    spills=s.spills + (Spill(f"{miss} balls of {ld.topping}", *miss_spill(t.color)),))
        return deliver(s, t), Effect(partly_missed(ld.topping, ld.source, t.color, miss), spilled=True)
    return deliver(s, t), Effect(dropped(ld.topping, ld.source, t.color))


SPEC = SkillSpec(
    name=S.DROP_FOOD,
    description="tip the food on the spoon into the bowl the hand is at",
    needs=(holds_spoon(), when(holding, _loaded), at_bowl("the bowl that should get the food"),
           in_reach(lambda sit: f"the {sit.target.color} bowl is too far to drop food into ({sit.distance:.2f} m away)",
                    lambda sit: f"pull the {sit.target.color} bowl closer (with an empty gripper) first",
                    lambda sit: ((S.PUT_SPOON_BACK,) if sit.holding else ()) + (S.move_skill(sit.target.color), S.PULL_BOWL_CLOSER))),
    course=_course,
    effect=_effect,
    ways=(DO, SHORT, NO_BOWL, PART_MISS),
)
