"""``stir``: stir the food in the bowl the hand is at.

The tray dips in exactly where a scoop does, draws two small circles just above the floor,
comes back towards the robot and out of the bowl the way a scoop does (so stirring reaches
exactly as far as scooping), then turns on its side above the bowl so that whatever it picked
up slides back in.
"""

from __future__ import annotations

import math

from quarc.sim.config import SceneConfig
from quarc.sim.frames import axis_angle, level_spoon, qmul, tilt_spoon
from quarc.skills.common import FELL_OFF, SCOOP_TILT, SAFE_HEIGHT, carry_quat, radial, towards_robot, tray_wp
from quarc.skills.context import SkillContext
from quarc.skills.path import Event, SkillPath
from quarc.skills.scoop import CLEARANCE, ENTRY, EXIT, flick
from quarc.tasks import skills as S
from quarc.world.specs.base import Course, Situation
from quarc.world.specs.common import FLICK
from quarc.world.specs.stir import stirred

SKILL = S.STIR

RADIUS = 0.015
LOOPS = 2
STEPS = 8
ROLL = math.radians(70)


def path(cfg: SceneConfig, x: float, y: float, color: str | None = None) -> SkillPath:
    u, v = radial(x, y)
    h = towards_robot(x, y)
    level = level_spoon(h)
    floor = cfg.table_top + cfg.bowl.base + cfg.bowl.wall_lift + CLEARANCE
    z = floor + 0.006
    above = cfg.table_top + cfg.bowl.height + 0.03
    e = (x + u[0] * ENTRY, y + u[1] * ENTRY)
    wps = [tray_wp((*e, above), level, 0.5, label="above"),
           tray_wp((*e, floor), level, 0.5, label="dip")]
    cx, cy = x + u[0] * (ENTRY - RADIUS), y + u[1] * (ENTRY - RADIUS)
    for i in range(1, LOOPS * STEPS + 1):
        a = 2 * math.pi * i / STEPS
        d = (math.cos(a) * RADIUS, math.sin(a) * RADIUS)
        wps.append(tray_wp((cx + u[0] * d[0] + v[0] * d[1], cy + u[1] * d[0] + v[1] * d[1], z), level, 0.12, label="stir"))
    s = (x + u[0] * EXIT, y + u[1] * EXIT)
    wps.append(tray_wp((*s, floor), level, 0.4, label="back"))
    # out of the bowl the way a scoop comes out (the same reach), then rolled onto its side
    # above the bowl so that whatever the tray picked up slides back in
    wps.append(tray_wp((*s, floor + 0.002), tilt_spoon(level, SCOOP_TILT), 0.4, label="tilt"))
    wps.append(tray_wp((*s, above), carry_quat(h, SCOOP_TILT), 0.5, label="lift"))
    side = qmul(level, axis_angle((1.0, 0.0, 0.0), ROLL))
    wps.append(tray_wp((x, y, above + 0.01), side, 0.5, event=Event.POUR, label="roll", check=False))
    lift = cfg.table_top + SAFE_HEIGHT - cfg.grip_depth - cfg.spoon.tray_z
    wps.append(tray_wp((*s, lift), carry_quat(h), 0.5, label="retreat", check=False))
    return SkillPath(SKILL, tuple(wps), target=color)


def reach_path(cfg: SceneConfig, x: float, y: float) -> SkillPath:
    return path(cfg, x, y)


def run(ctx: SkillContext, sit: Situation, course: Course) -> str:
    c = sit.target.color
    if course.way == FLICK:
        return flick(ctx, c)
    before = ctx.spoon_load()
    tofu = ctx.tofu_on_spoon()
    x, y = ctx.bowl_xy(c)
    ctx.lose_food("on the table", f"it was stirred out of the {c} bowl")
    ctx.follow(path(ctx.cfg, x, y, c), target=c)
    ctx.lose_food(*FELL_OFF)
    if before or tofu:
        ctx.record_transfers(before, tofu)
        return stirred(c, True)
    return stirred(c, False)
