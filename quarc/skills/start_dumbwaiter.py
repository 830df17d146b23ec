"""``start_dumbwaiter``: press the call button beside the shaft; the lift goes up."""

from __future__ import annotations

from quarc.sim.config import SceneConfig
from quarc.skills.common import SAFE_HEIGHT, hand_wp
from quarc.skills.context import SkillContext
from quarc.skills.path import CLOSED, Event, SkillPath
from quarc.tasks import skills as S
from quarc.world.specs.base import Course, Situation
from quarc.world.specs.start_dumbwaiter import went_up

SKILL = S.START_DUMBWAITER

PRESS = 0.012
LIFT_TIME = 2.0  # seconds the lift takes to go up


def button_top(cfg: SceneConfig) -> tuple[float, float, float]:
    x, y = cfg.button_xy
    return (x, y, cfg.table_top + cfg.button_height)


def path(cfg: SceneConfig) -> SkillPath:
    x, y, z = button_top(cfg)
    tip = z + 0.05  # fingertips on the button
    yaw = 0.0
    hover = max(cfg.table_top + SAFE_HEIGHT, tip + 0.08)
    wps = (
        hand_wp((x, y, hover), yaw, 0.6, gripper=CLOSED, label="hover"),
        hand_wp((x, y, tip), yaw, 0.4, label="touch"),
        hand_wp((x, y, tip - PRESS), yaw, 0.3, event=Event.PRESS, label="press"),
        hand_wp((x, y, hover), yaw, 0.4, label="release"),
        hand_wp((x - 0.12, y - 0.15, hover), yaw, LIFT_TIME, label="wait for the lift", check=False),
    )
    return SkillPath(SKILL, wps)


def run(ctx: SkillContext, sit: Situation, course: Course) -> str:
    ctx.follow(path(ctx.cfg))
    ctx.place_hand(None)
    return went_up(sit.state.dumbwaiter)
