"""What a skill spec is made of.

A :class:`SkillSpec` says, for one kind of skill, everything both worlds agree on: the line that
describes it in the prompt, its preconditions (each a :data:`Need`: a predicate check that gives
a :class:`~quarc.world.affordance.Failure` with its fix, or None), which :class:`Course` executing
it takes in a given situation (as intended, a named mishap, or no effect at all: this is where
"executed anyway" is decided, for the symbolic world and MuJoCo alike), its symbolic effect for
every course, and which attempts the judge counts even when they do nothing (:class:`Tally`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from enum import Enum
from typing import Callable, NamedTuple

from quarc.world.affordance import FINAL, Affordance, Failure
from quarc.world.layout import Layout
from quarc.world.predicates import food_on_hand, spoon_on_hand, target
from quarc.world.state import BowlState, WorldState


class Situation(NamedTuple):
    """What a spec looks at: the skill as asked, the state, the layout and the bowl at hand (a
    tuple: the oracle's search makes one per expansion)."""

    skill: str
    state: WorldState
    layout: Layout
    target: BowlState | None  # the bowl the hand is at, if it is usable (predicates.target)
    holding: bool  # the spoon is in the gripper (predicates.spoon_on_hand)
    loaded: bool  # ... with food on it (predicates.food_on_hand)

    @classmethod
    def of(cls, skill: str, state: WorldState, layout: Layout) -> "Situation":
        return cls(skill, state, layout, target(state), spoon_on_hand(state), food_on_hand(state))

    @property
    def distance(self) -> float:
        """Distance of the bowl at hand from the robot base (m)."""
        return math.hypot(self.target.x, self.target.y)


#: A precondition: a predicate check giving the failure (with its fix) or None when it holds.
Need = Callable[[Situation], Failure | None]

DO = "do"  # the course of a skill executed as intended
NONE = "none"  # the course of a skill that has no physical effect


@dataclass(frozen=True)
class Course:
    """How executing a skill goes: ``DO`` (as intended, with whatever the failed preconditions
    cause on the way, e.g. a blocking bowl knocked over), a named mishap of that skill (``flick``,
    ``short``, ...), or ``NONE`` with ``why`` it does nothing."""

    way: str = DO
    why: str = ""

    @property
    def no_effect(self) -> bool:
        return self.way == NONE

    @property
    def effect(self) -> str:
        """The effect sentence of a course without effect."""
        return f"no effect: {self.why}"


GO = Course(DO)


def nothing(why: str) -> Course:
    return Course(NONE, why)


@dataclass(frozen=True)
class Effect:
    """What a course did, in words, and whether food was spilled or bowls knocked over."""

    text: str
    spilled: bool = False
    knocked: tuple[str, ...] = ()
    #: a fault's course that found nothing to act on went as intended: the fault did not strike
    #: (:meth:`quarc.world.faults.FaultPlan.withdraw`)
    unstruck: bool = False


class Tally(Enum):
    """Attempts the judge counts whether or not they do anything: door operations and starts."""

    DOOR_OPEN = "open"
    DOOR_CLOSE = "close"
    START = "start"

    def record(self, s: WorldState) -> WorldState:
        if self is Tally.START:
            return replace(s, starts=s.starts + 1)
        return replace(s, door_ops=s.door_ops + (self.value,))


@dataclass(frozen=True)
class SkillSpec:
    name: str  # the skill's kind (quarc.tasks.skills.kind): a canonical name, or MOVE_TO_BOWL
    description: str  # one line for the prompt
    needs: tuple[Need, ...]  # the preconditions, in the order their failures are reported
    course: Callable[[Situation, Affordance], Course]  # the course of an execution, feasible or not
    effect: Callable[[Situation, Course, Affordance], tuple[WorldState, Effect]]  # symbolic, every course but NONE
    ways: tuple[str, ...] = (DO,)  # the courses besides NONE that ``course`` gives; every world implements each
    tally: Tally | None = None

    def check(self, sit: Situation) -> Affordance:
        failures = []
        for need in self.needs:
            f = need(sit)
            if f is not None:
                failures.append(f)
        return Affordance(sit.skill, tuple(failures))


def when(condition: Callable[[Situation], bool], need: Need) -> Need:
    """``need``, checked only where ``condition`` holds (a precondition that presupposes another)."""

    def guarded(sit: Situation) -> Failure | None:
        return need(sit) if condition(sit) else None

    return guarded


def not_a_skill(skill: str) -> Failure:
    return Failure(skill, "skill", f"{skill!r} is not a skill", f"{FINAL}: choose a skill from the skill set", final=True)


def unknown(skill: str) -> Course:
    """The course of a name that is no skill."""
    return nothing(f"{skill!r} is not a skill")
