"""The affordance check's answer: :class:`Failure` (a precondition that does not hold, why, and
what would fix it) and :class:`Affordance` (all of them for one skill).

``str(failure)`` is the feedback sentence the affordance-guided planner puts into its next prompt.
"""

from __future__ import annotations

from dataclasses import dataclass

from quarc.tasks.skills import DONE

#: In a remedy: a move to some bowl (the fix names the bowl by its role: "the bowl to scoop from").
ANY_MOVE = "move_to_*"
#: The words a fix begins with when no skill can remove its condition (``Failure.final``).
FINAL = "no skill can undo this"


@dataclass(frozen=True)
class Failure:
    """One precondition that does not hold. ``fix`` is what the feedback tells the planner; what
    it names is in ``remedy`` (the skills, in order, :data:`ANY_MOVE` for a move to a bowl named
    by its role; None when the fix names no skills), ``final`` (nothing the skill set can do
    removes the condition; the fix says so) or ``moot`` (what the skill would do is done
    already). :func:`quarc.world.fixes.truthful` makes every fix true in the state at hand."""

    skill: str
    predicate: str  # one of predicates.PREDICATES, or "bowl_exists", "bowl_has_food", "staging_free", "skill"
    reason: str
    fix: str
    bowls: tuple[str, ...] = ()  # bowls involved (the blocker, the far bowl, ...)
    remedy: tuple[str, ...] | None = None
    final: bool = False
    moot: bool = False

    def __str__(self) -> str:
        return f"Cannot do {self.skill} because {self.reason}; {self.fix}."

    def to_dict(self) -> dict:
        out = {"skill": self.skill, "predicate": self.predicate, "reason": self.reason,
               "fix": self.fix, "bowls": list(self.bowls), "message": str(self)}
        if self.remedy is not None:
            out["remedy"] = list(self.remedy)
        out.update({k: True for k in ("final", "moot") if getattr(self, k)})
        return out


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
