"""``DONE``: the planner says the instruction is complete; the arm does nothing."""

from __future__ import annotations

from quarc.skills.context import SkillContext
from quarc.tasks import skills as S
from quarc.world.specs.base import Course, Situation
from quarc.world.specs.done import DONE_TEXT

SKILL = S.DONE


def run(ctx: SkillContext, sit: Situation, course: Course) -> str:
    return DONE_TEXT
