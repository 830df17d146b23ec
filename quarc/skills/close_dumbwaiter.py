"""``close_dumbwaiter``: take the open door's handle and swing it shut (:mod:`quarc.skills.door`)."""

from __future__ import annotations

from quarc.sim.config import SceneConfig
from quarc.skills.context import SkillContext
from quarc.skills.door import run_swing, swing
from quarc.skills.path import SkillPath
from quarc.tasks import skills as S
from quarc.world.specs.base import Course, Situation

SKILL = S.CLOSE_DUMBWAITER


def path(cfg: SceneConfig) -> SkillPath:
    return swing(cfg, cfg.door_open_angle, 0.0, SKILL)


def run(ctx: SkillContext, sit: Situation, course: Course) -> str:
    return run_swing(ctx, path(ctx.cfg), opened=False)
