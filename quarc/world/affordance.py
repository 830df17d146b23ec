"""The affordance check's answer: :class:`Failure` (a precondition that does not hold, why, and
what would fix it) and :class:`Affordance` (all of them for one skill).

``str(failure)`` is the feedback sentence the affordance-guided planner puts into its next prompt.
"""

from __future__ import annotations

from dataclasses import dataclass

from quarc.tasks.skills import DONE


@dataclass(frozen=True)
class Failure:
    skill: str
    predicate: str  # one of predicates.PREDICATES, or "bowl_exists", "bowl_has_food", "staging_free", "skill"
    reason: str
    fix: str
    bowls: tuple[str, ...] = ()  # bowls involved (the blocker, the far bowl, ...)

    def __str__(self) -> str:
        return f"Cannot do {self.skill} because {self.reason}; {self.fix}."

    def to_dict(self) -> dict:
        return {"skill": self.skill, "predicate": self.predicate, "reason": self.reason,
                "fix": self.fix, "bowls": list(self.bowls), "message": str(self)}


@dataclass(frozen=True)
class Affordance:
    skill: str
    failures: tuple[Failure, ...] = ()

    @property
    def feasible(self) -> bool:
        return not self.failures

    def __bool__(self) -> bool:
        return self.feasible

    @property
    def feedback(self) -> str:
        return " ".join(str(f) for f in self.failures)

    def failed(self, predicate: str) -> Failure | None:
        """The failure of ``predicate``, if that precondition does not hold."""
        return next((f for f in self.failures if f.predicate == predicate), None)

    def to_dict(self) -> dict:
        return {"skill": self.skill, "feasible": self.feasible, "failures": [f.to_dict() for f in self.failures]}


#: The affordance of ``DONE``, which has no preconditions: what a planner or the gym env records
#: for it without asking the world.
DONE_AFFORDANCE = Affordance(DONE)
