"""``DONE``: the planner says the instruction is complete. Nothing happens; the judge decides."""

from __future__ import annotations

from quarc.tasks import skills as S
from quarc.world.specs.base import GO, Effect, SkillSpec

DONE_TEXT = "done"

SPEC = SkillSpec(
    name=S.DONE,
    description="the instruction is complete; stop",
    needs=(),
    course=lambda sit, aff: GO,
    effect=lambda sit, course, aff: (sit.state, Effect(DONE_TEXT)),
)
