"""``scoop``: take a spoonful from the bowl the hand is at.

The tray points at the robot, its tip a little down (a wedge: a level tray's tip is a vertical
face that only pushes the balls ahead of it, a lowered one slides under them), enters the pile
on the far side of the bowl centre, sweeps towards the robot just above the floor, tilts tip up
about the bottom of its back wall (so nothing is pressed into the floor), waits for the load to
settle and lifts slowly: what the tray cannot hold falls back into the bowl while the tray is
still inside it; it pauses there (the carrying tilt, about the same back edge) and rises to the
moving height. The reach of this path (the hand is ``tray_x`` farther out than the tray, close
to the table) is what makes far bowls unreachable for scooping.
"""

from __future__ import annotations

import math

from quarc.sim.config import SceneConfig
from quarc.sim.frames import add, level_spoon, rotate, tilt_spoon
from quarc.skills.common import CARRY_TILT, FELL_OFF, SCOOP_TILT, SAFE_HEIGHT, carry_quat, radial, towards_robot, tray_wp
from quarc.skills.context import SkillContext
from quarc.skills.path import Event, SkillPath
from quarc.tasks import skills as S
from quarc.world.specs.base import Course, Situation
from quarc.world.specs.common import FLICK, flick_spill, flicked
from quarc.world.faults import EMPTY_SCOOP, SHORT_SCOOP
from quarc.world.specs.scoop import came_up_empty, came_up_short, holds, short_share

SKILL = S.SCOOP

ENTRY = 0.005  # tray centre this far beyond the bowl centre when it dips in
EXIT = -0.020  # ... and this far when the sweep ends (towards the robot: the tip's corners meet the near wall)
CLEARANCE = 0.004  # tray floor top above the bowl's floor top at the tip while sweeping
SWEEP_PITCH = math.radians(6.0)  # tip down while dipping and sweeping, about the tip's bottom edge
TILT_TIME = 0.6
SWEEP_TIME = 0.7


def tipped_about_back(cfg: SceneConfig, p, level, angle: float):
    """The tray at ``p`` (level, orientation ``level``) turned ``angle`` about the bottom edge
    of its back wall, which stays where it is (nothing is pushed into the floor)."""
    return _turned(cfg, p, level, angle, -1.0)


def tipped_about_tip(cfg: SceneConfig, p, level, angle: float):
    """The same about the bottom edge of the open tip (a positive ``angle`` raises the back)."""
    return _turned(cfg, p, level, angle, 1.0)


def _turned(cfg: SceneConfig, p, level, angle: float, end: float):
    sp = cfg.spoon
    edge = (end * sp.tray_length / 2, 0.0, -sp.thickness)
    pivot = add(p, rotate(level, edge))
    q = tilt_spoon(level, angle)
    return add(pivot, rotate(q, tuple(-c for c in edge))), q


def path(cfg: SceneConfig, x: float, y: float, color: str | None = None) -> SkillPath:
    u, _ = radial(x, y)
    h = towards_robot(x, y)
    level = level_spoon(h)
    floor = cfg.table_top + cfg.bowl.base + cfg.bowl.wall_lift + CLEARANCE
    above = cfg.table_top + cfg.bowl.height + 0.03
    e = (x + u[0] * ENTRY, y + u[1] * ENTRY)
    s = (x + u[0] * EXIT, y + u[1] * EXIT)
    lift = cfg.table_top + SAFE_HEIGHT - cfg.grip_depth - cfg.spoon.tray_z
    pt, qt = tipped_about_back(cfg, (*s, floor), level, SCOOP_TILT)
    # the lifted tray (``pt`` raised to ``above``) turned on about the same back edge to the carrying tilt
    pc, qc = tipped_about_back(cfg, (*s, above - (pt[2] - floor)), level, CARRY_TILT)
    pd, qd = tipped_about_tip(cfg, (*e, floor), level, SWEEP_PITCH)
    ps, qs = tipped_about_tip(cfg, (*s, floor), level, SWEEP_PITCH)
    wps = (
        tray_wp((pd[0], pd[1], above), qd, 0.5, label="above"),
        tray_wp(pd, qd, 0.6, label="dip"),
        tray_wp(ps, qs, SWEEP_TIME, event=Event.CAPTURE, label="sweep"),
        tray_wp(pt, qt, TILT_TIME, label="tilt"),
        tray_wp(pt, qt, 0.4, label="settle"),
        tray_wp((pt[0], pt[1], above), qt, 1.0, label="lift"),  # slowly: what the tray cannot hold falls back in
        tray_wp(pc, qc, 0.6, label="carry", check=False),
        tray_wp((pc[0], pc[1], lift), qc, 0.5, label="retreat", check=False),
    )
    return SkillPath(SKILL, wps, target=color)


def far_path(cfg: SceneConfig, x: float, y: float, color: str | None = None) -> SkillPath:
    """What the arm does when the bowl is out of reach: the tray comes down towards the bowl's
    near rim as far as the arm allows, catches it (``contact_rim``: food is flicked out onto the
    table) and lifts away."""
    u, _ = radial(x, y)
    h = towards_robot(x, y)
    level = level_spoon(h)
    rim = cfg.table_top + cfg.bowl.height + cfg.bowl.wall_lift
    r = cfg.bowl.rim_radius
    near = (x - u[0] * r, y - u[1] * r)
    lift = cfg.table_top + SAFE_HEIGHT - cfg.grip_depth - cfg.spoon.tray_z
    wps = (
        tray_wp((*near, rim + 0.04), level, 0.5, label="above"),
        tray_wp((*near, rim + 0.006), level, 0.4, event=Event.CONTACT_RIM, label="rim"),
        tray_wp((near[0] - u[0] * 0.04, near[1] - u[1] * 0.04, rim + 0.05), carry_quat(h), 0.4, label="flick"),
        tray_wp((near[0] - u[0] * 0.06, near[1] - u[1] * 0.06, lift), carry_quat(h), 0.4, label="retreat"),
    )
    return SkillPath(SKILL, wps, target=color)


def reach_path(cfg: SceneConfig, x: float, y: float) -> SkillPath:
    return path(cfg, x, y)


def flick(ctx: SkillContext, color: str) -> str:
    """The bowl is out of reach (scoop, stir): the spoon meets its near rim and flicks food out."""
    x, y = ctx.bowl_xy(color)
    ctx.lose_food(*flick_spill(color))
    ctx.follow(far_path(ctx.cfg, x, y, color), target=color)
    ctx.lose_food(*FELL_OFF)
    return flicked(color)


def run(ctx: SkillContext, sit: Situation, course: Course) -> str:
    c = sit.target.color
    if course.way == FLICK:
        return flick(ctx, c)
    x, y = ctx.bowl_xy(c)
    ctx.lose_food("on the table", f"it fell off the spoon while scooping from the {c} bowl")
    ctx.follow(path(ctx.cfg, x, y, c), target=c)
    ctx.lose_food(*FELL_OFF)
    ld = ctx.state.load
    if course.way == EMPTY_SCOOP:  # an injected fault: everything falls back in as the spoon lifts
        ctx.fall_back(c)
        return came_up_empty(c)
    if course.way == SHORT_SCOOP and ld is not None and ld.balls >= 2:  # an injected fault: about half falls back in
        ctx.fall_back(c, ld.balls - short_share(ld.balls))
        ld = ctx.state.load
        return came_up_short(ld.balls, ld.topping, c)
    if course.way == SHORT_SCOOP:  # a spoonful of one ball (or none) cannot come up short: no fault struck
        ctx.unstruck()
    if ld is None:
        return f"the spoon came up empty from the {c} bowl"
    return holds(ld.topping, c)
