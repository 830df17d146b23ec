"""Preconditions, courses and sentences that several skill specs share."""

from __future__ import annotations

from dataclasses import replace

from quarc.world import predicates as P
from quarc.tasks import skills as S
from quarc.world.affordance import ANY_MOVE, FINAL, Affordance, Failure
from quarc.world.specs.base import Course, Effect, Need, Situation, nothing
from quarc.world.specs.effects import load_words, take
from quarc.world.state import Spill

NOT_HOLDING = "the gripper is not holding the spoon"
HOLDING = "the gripper is holding the spoon"
NOT_AT_BOWL = "the hand is not at a bowl"
#: why a skill that takes something with the gripper does nothing while the spoon is held
CANNOT_TAKE_RIM = "the gripper holds the spoon and cannot take the rim"
CANNOT_TAKE_HANDLE = "the gripper holds the spoon and cannot take the handle"
#: the cause of a bowl knocked over by the arm taking or returning the spoon
HOLDER_HIT = "the arm hit it on the way to the tool holder"


def holding(sit: Situation) -> bool:
    return sit.holding


def not_holding(sit: Situation) -> bool:
    return not sit.holding


def holds_spoon(fix: str = "grasp the spoon first", moot: bool = False) -> Need:
    """The spoon is in the gripper (``moot``: the skill's own aim is that it is not)."""

    def need(sit: Situation) -> Failure | None:
        if sit.holding:
            return None
        return Failure(sit.skill, "spoon_on_hand", NOT_HOLDING, fix, remedy=None if moot else (S.GRASP_SPOON,), moot=moot)

    return need


def hand_free(sit: Situation) -> Failure | None:
    """The gripper is empty."""
    if not sit.holding:
        return None
    return Failure(sit.skill, "spoon_on_hand", HOLDING, "put the spoon back first", remedy=(S.PUT_SPOON_BACK,))


def spoon_empty(reason: str, fix: str) -> Need:
    """No food on the spoon (when there is one in the gripper): the fix drops it into a bowl."""

    def need(sit: Situation) -> Failure | None:
        return Failure(sit.skill, "food_on_hand", reason, fix, remedy=(ANY_MOVE, S.DROP_FOOD)) if sit.loaded else None

    return need


def at_bowl(what: str) -> Need:
    """The hand is at a bowl (``what``: the bowl the fix tells the planner to move to)."""

    def need(sit: Situation) -> Failure | None:
        if sit.target is not None:
            return None
        return Failure(sit.skill, "close_to_target", NOT_AT_BOWL, f"move to {what} first", remedy=(ANY_MOVE,))

    return need


def in_reach(reason, fix, remedy=None) -> Need:
    """The bowl at hand is within the skill's reach; ``reason`` and ``fix`` give the words for a
    situation (the bowl is ``sit.target``), ``remedy`` the skills the fix names (None: the fix
    names none, as "choose another bowl")."""

    def need(sit: Situation) -> Failure | None:
        t = sit.target
        if t is None or sit.layout.reachable(sit.skill, t.x, t.y):
            return None
        return Failure(sit.skill, "reachable", reason(sit), fix(sit), (t.color,),
                       remedy=remedy(sit) if remedy is not None else None)

    return need


def bowl_has_food(sit: Situation) -> Failure | None:
    t = sit.target
    if t is None or t.has_food:
        return None
    return Failure(sit.skill, "bowl_has_food", f"the {t.color} bowl is empty", "choose a bowl with food", (t.color,),
                   remedy=(ANY_MOVE,))


def _blocked(sit: Situation, predicate: str, blockers: list[str], what: str) -> Failure | None:
    if not blockers:
        return None
    c = blockers[0]
    return Failure(sit.skill, predicate, f"the {c} bowl stands in the way of {what}",
                   f"move to the {c} bowl and pull it closer to the middle of the table first", tuple(blockers),
                   remedy=(S.move_skill(c), S.PULL_BOWL_CLOSER))


def holder_clear(sit: Situation) -> Failure | None:
    """No bowl where the arm passes to take or return the spoon."""
    return _blocked(sit, "obstacle_blocked_holder", P.holder_blockers(sit.state, sit.layout), "the tool holder")


def door_clear(sit: Situation) -> Failure | None:
    """No bowl in the area the dumbwaiter door sweeps."""
    return _blocked(sit, "obstacle_blocked_dumbwaiter", P.door_blockers(sit.state, sit.layout), "the dumbwaiter door")


def gripper_blocked(sit: Situation, aff: Affordance) -> Course | None:
    """Why a skill that takes the bowl at hand by its rim cannot even start, if it cannot."""
    if sit.holding:
        return nothing(CANNOT_TAKE_RIM)
    if sit.target is None:
        return nothing(NOT_AT_BOWL)
    if aff.failed("reachable"):
        return nothing(f"the {sit.target.color} bowl is out of reach")
    return None


def knocked_over(colors, by: str = "it") -> str:
    """The clause an effect sentence ends with when bowls were knocked over ('' when none)."""
    return f"; {by} knocked over the {', '.join(colors)} bowl" if colors else ""


# --- spoon work in the bowl at hand: scoop and stir -------------------------------------------------
FLICK = "flick"  # the bowl is out of reach: the spoon catches its near rim and flicks food out


def spoon_work_needs(verb: str) -> tuple[Need, ...]:
    """The preconditions of working the bowl at hand with the spoon (``verb``: "scoop from", "stir")."""

    def too_far(sit: Situation) -> str:
        return f"the {sit.target.color} bowl is too far to {verb} ({sit.distance:.2f} m away)"

    def pull_first(sit: Situation) -> str:
        steps = "put the spoon back, then move to" if sit.holding else "move to"
        return f"{steps} the {sit.target.color} bowl and pull it closer first"

    def pull_skills(sit: Situation) -> tuple[str, ...]:
        back = (S.PUT_SPOON_BACK,) if sit.holding else ()
        return (*back, S.move_skill(sit.target.color), S.PULL_BOWL_CLOSER)

    return (holds_spoon(), spoon_empty("the spoon already holds food", "drop it into a bowl first"),
            at_bowl(f"the bowl to {verb}"), in_reach(too_far, pull_first, pull_skills), bowl_has_food)


def spoon_work_course(sit: Situation, aff: Affordance, full_spoon_stops: bool) -> Course:
    """Scooping or stirring: nothing without the spoon, a bowl or food in it (or, for a scoop, with
    a full spoon); a bowl out of reach is flicked."""
    if not sit.holding:
        return nothing(NOT_HOLDING)
    t = sit.target
    if t is None:
        return nothing(NOT_AT_BOWL)
    if full_spoon_stops and sit.state.load is not None:
        return nothing("the spoon is already full")
    if not t.has_food:
        return nothing(f"the {t.color} bowl is empty")
    if aff.failed("reachable"):
        return Course(FLICK)
    return Course()


def flick_spill(color: str) -> tuple[str, str]:
    """Where the food a flick throws out lands, and why."""
    return f"on the table in front of the {color} bowl", f"the {color} bowl was too far; the spoon caught its rim"


def flicked(color: str) -> str:
    return f"the spoon could not reach into the {color} bowl and flicked food onto the table"


def flick(sit):
    """The symbolic flick (scoop and stir): a spoonful out of the bowl at hand, onto the table."""
    t = sit.target
    bowl, ld = take(t)
    s = sit.state.with_bowl(bowl)
    s = replace(s, spills=s.spills + (Spill(load_words(ld), *flick_spill(t.color)),))
    return s, Effect(flicked(t.color), spilled=True)


# --- the dumbwaiter door: open and close ---------------------------------------------------------------
def door_not_already(opened: bool) -> Need:
    """The door is not already where the skill would bring it (``opened``: the skill opens it)."""
    word = "open" if opened else "closed"

    def need(sit: Situation) -> Failure | None:
        if sit.state.door_open != opened:
            return None
        return Failure(sit.skill, "dumbwaiter_opened", f"the dumbwaiter door is already {word}", "go on with the next step",
                       moot=True)

    return need


def door_course(opened: bool):
    """Opening (``opened``) or closing the door: nothing if it is there already or the spoon is held."""
    word = "open" if opened else "closed"

    def course(sit: Situation, aff: Affordance) -> Course:
        if sit.state.door_open == opened:
            return nothing(f"the door is already {word}")
        if sit.holding:
            return nothing(CANNOT_TAKE_HANDLE)
        return Course()

    return course


def door_swung(opened: bool) -> tuple[str, str]:
    """The effect sentence of a door swung open or shut, and the cause of a bowl it knocks over."""
    return (f"the dumbwaiter door is {'open' if opened else 'closed'}",
            f"the dumbwaiter door hit it as it {'opened' if opened else 'closed'}")
