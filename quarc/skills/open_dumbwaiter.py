"""``open_dumbwaiter``: take the door handle and swing the door open through 90 degrees, towards
the robot (:mod:`quarc.skills.door`)."""

from __future__ import annotations

from quarc.sim.config import SceneConfig
from quarc.skills.context import SkillContext
from quarc.skills.door import run_swing, swing
from quarc.skills.path import SkillPath
from quarc.tasks import skills as S
from quarc.world.specs.base import Course, Situation

SKILL = S.OPEN_DUMBWAITER


def path(cfg: SceneConfig) -> SkillPath:
    return swing(cfg, 0.0, cfg.door_open_angle, SKILL)


def run(ctx: SkillContext, sit: Situation, course: Course) -> str:
    return run_swing(ctx, path(ctx.cfg), opened=True)
