"""Executing a skill in the symbolic model: the next state and the :class:`Outcome`.

``apply(state, skill)`` never raises for a bad skill. The skill's spec (:mod:`quarc.world.specs`)
decides the course of the execution, feasible or not, and gives its symbolic effect: an
infeasible skill has the physical outcome a person would expect (the same course the MuJoCo
world takes; ``docs/WORLD.md`` lists them), and the outcome says which:

- out-of-reach scoop or stir: the spoon catches the near rim and flicks food onto the table
  (spill); out-of-reach drop: the food lands short of the bowl (spill);
- grasping or returning the spoon past a blocking bowl: the arm knocks that bowl over
  (knocked, its food spilled), then completes the grasp or the return;
- returning the spoon with food on it: the food falls beside the holder (spill);
- opening the door into a bowl: the door knocks it over; putting a bowl through the closed door:
  the bowl hits the door and tips over; pulling a bowl onto another: the other is knocked over;
- everything else that cannot be done (scooping with an empty gripper, dropping with an empty
  spoon, opening an open door, an unknown skill, ...) has no effect.
"""

from __future__ import annotations

from dataclasses import dataclass

from quarc.world.affordance import Affordance
from quarc.world.layout import DEFAULT_LAYOUT, Layout
from quarc.world.specs import attempt
from quarc.world.state import WorldState


@dataclass(frozen=True)
class Outcome:
    skill: str
    affordance: Affordance
    effect: str  # what happened, in words
    no_effect: bool = False
    spilled: bool = False
    knocked: tuple[str, ...] = ()

    @property
    def feasible(self) -> bool:
        return self.affordance.feasible

    def to_dict(self) -> dict:
        return {
            "skill": self.skill, "feasible": self.feasible, "effect": self.effect,
            "no_effect": self.no_effect, "spilled": self.spilled, "knocked": list(self.knocked),
            "failures": [f.to_dict() for f in self.affordance.failures],
        }


def apply(s: WorldState, skill: str, layout: Layout = DEFAULT_LAYOUT,
          affordance: Affordance | None = None, faults=None) -> tuple[WorldState, Outcome]:
    """Execute ``skill`` (canonical name) in ``s``; return the next state and the outcome.
    ``affordance``: its preconditions in ``s`` when the caller has checked them already;
    ``faults``: the episode's :class:`~quarc.world.faults.FaultPlan`, which may turn the course
    into a fault's."""
    spec, sit, aff, course = attempt(skill, s, layout, affordance)
    if faults is not None and spec is not None:
        course = faults.strike(sit, aff, course)
    if spec is not None and spec.tally is not None:
        sit = sit._replace(state=spec.tally.record(s))
    if course.no_effect:
        return sit.state, Outcome(skill, aff, course.effect, no_effect=True)
    s2, eff = spec.effect(sit, course, aff)
    if eff.unstruck and faults is not None:
        faults.withdraw()
    return s2, Outcome(skill, aff, eff.text, spilled=eff.spilled, knocked=eff.knocked)
