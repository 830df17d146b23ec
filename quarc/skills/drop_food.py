"""``drop_food``: tip the food on the spoon into the bowl the hand is at.

The spoon points towards the robot turned 75 degrees about the vertical (``HEADING``), comes
above the bowl still tipped up as it is carried (less so, and lower, above a bowl near the end of
the drop's reach, where the stretched arm cannot hold the tipped spoon), levels with the tray
centre over the bowl centre, then turns 65 degrees tip down about the tray centre and is shaken; the food slides
out of the open tip, which stays within 3 cm of the bowl centre. The heading sets how far the
pour reaches: the hand must hold a steep, sideways tilt above the bowl (the drop reaches
about 0.79 m, see ``docs/WORLD.md``).
"""

from __future__ import annotations

import math

from quarc.sim.config import SceneConfig
from quarc.sim.frames import add, level_spoon, rotate, tilt_spoon
from quarc.skills.common import FELL_OFF, SCOOP_TILT, SAFE_HEIGHT, carry_quat, radial, towards_robot, tray_wp
from quarc.skills.context import SkillContext
from quarc.skills.path import Event, SkillPath
from quarc.tasks import skills as S
from quarc.world.specs.base import Course, Situation
from quarc.world.faults import PART_MISS
from quarc.world.specs.drop_food import (
    FELL, NO_BOWL, NO_BOWL_SPILL, SHORT, dropped, landed_short, miss_spill, missed_share, partly_missed, short_spill,
)

SKILL = S.DROP_FOOD

HEADING = math.radians(75)  # from "towards the robot", counter-clockwise seen from above
PIVOT = 0.0  # where along the tray the spoon turns: 0 its centre, 1 its tip
START = SCOOP_TILT  # still tipped up when it arrives above the bowl: nothing rolls out on the way
START_HEIGHT = 0.02  # ... and this much above where it levels
START_HEIGHT_FAR = 0.01  # ... but only this much, and level, above a bowl ``START_FAR`` out
#: Bowls this far from the robot base (m) and beyond are approached level and 1 cm above: with
#: the spoon tipped up the hand was out of reach above bowls from 0.76 m on, though the pour
#: itself reaches 0.79 m. In between, tilt and height shrink linearly from ``START_NEAR`` on.
START_NEAR, START_FAR = 0.75, 0.79
POUR = math.radians(65)
SHAKE = math.radians(8)
ABOVE_RIM = 0.015  # tray floor above the rim at full pour
RETREAT = 0.10  # afterwards the tray goes up and this much towards the robot


def heading(x: float, y: float) -> float:
    return towards_robot(x, y) + HEADING


def _pivot(cfg: SceneConfig) -> tuple[float, float, float]:
    """The point the spoon turns about while pouring, from the tray centre, in the spoon frame:
    the middle of the tray's open tip, so the food leaves from one spot above the bowl."""
    return (PIVOT * cfg.spoon.tray_length / 2, 0.0, 0.0)


def tray_at(cfg: SceneConfig, x: float, y: float, angle: float):
    """Tray pose when tipped ``angle``: the tip stays above the bowl centre (x, y)."""
    level = level_spoon(heading(x, y))
    P = (x, y, cfg.table_top + cfg.bowl.height + cfg.bowl.wall_lift + ABOVE_RIM)
    back = tuple(-c for c in _pivot(cfg))
    q = tilt_spoon(level, angle)
    return add(P, rotate(q, back)), q


def approach(x: float, y: float) -> tuple[float, float]:
    """Tilt and height above the levelled pose with which the spoon arrives above (x, y)."""
    f = min(1.0, max(0.0, (math.hypot(x, y) - START_NEAR) / (START_FAR - START_NEAR)))
    return START * (1.0 - f), START_HEIGHT + (START_HEIGHT_FAR - START_HEIGHT) * f


def path(cfg: SceneConfig, x: float, y: float, color: str | None = None) -> SkillPath:
    tilt, dz = approach(x, y)
    pa, qa = tray_at(cfg, x, y, tilt)
    p0, q0 = tray_at(cfg, x, y, 0.0)
    lift = cfg.table_top + SAFE_HEIGHT - cfg.grip_depth - cfg.spoon.tray_z
    wps = [tray_wp((pa[0], pa[1], pa[2] + dz), qa, 0.6, label="above", check=False),
           tray_wp(p0, q0, 0.5, label="level")]
    for a, dur, ev, lab in ((POUR * 0.5, 0.5, None, "tip"), (POUR, 0.5, Event.POUR, "pour"),
                            (POUR - SHAKE, 0.2, None, "shake"), (POUR + SHAKE, 0.25, None, "shake"),
                            (POUR, 0.2, None, "shake")):
        p, q = tray_at(cfg, x, y, a)
        wps.append(tray_wp(p, q, dur, event=ev, label=lab))
    wps.append(tray_wp((p0[0], p0[1], p0[2] + 0.02), q0, 0.5, label="back", check=False))
    n = math.hypot(p0[0], p0[1]) or 1.0
    back = (p0[0] - p0[0] / n * RETREAT, p0[1] - p0[1] / n * RETREAT, lift)
    wps.append(tray_wp(back, carry_quat(towards_robot(x, y)), 0.6, label="retreat", check=False))
    return SkillPath(SKILL, tuple(wps), target=color)


def table_path(cfg: SceneConfig, x: float, y: float, z: float) -> SkillPath:
    """Tipping the spoon where it is (no bowl at hand): the food falls onto whatever is below."""
    h = towards_robot(x, y)
    level = level_spoon(h)
    wps = (
        tray_wp((x, y, z), level, 0.4, label="level"),
        tray_wp((x, y, z), tilt_spoon(level, POUR), 0.6, event=Event.DUMP, label="pour"),
        tray_wp((x, y, z), carry_quat(h), 0.5, label="back", check=False),
    )
    return SkillPath(SKILL, wps)


SHORT_BY = 0.12  # an unreachable drop pours this far short of the bowl centre, towards the robot


def reach_path(cfg: SceneConfig, x: float, y: float) -> SkillPath:
    return path(cfg, x, y)


def run(ctx: SkillContext, sit: Situation, course: Course) -> str:
    ld = sit.state.load
    before = ctx.spoon_load()
    tofu = ctx.tofu_on_spoon()
    if course.way == NO_BOWL:
        x, y, z = ctx.tray_position()
        ctx.lose_food(*NO_BOWL_SPILL)
        ctx.follow(table_path(ctx.cfg, x, y, z))
        into = ctx.record_transfers(before, tofu)
        ctx.lose_food(*FELL_OFF)
        if into:
            return f"the food fell into the {', '.join(into)} bowl below the spoon"
        return FELL
    c = sit.target.color
    x, y = ctx.bowl_xy(c)
    if course.way == SHORT:
        u, _ = radial(x, y)
        ctx.lose_food(*short_spill(c))
        ctx.follow(path(ctx.cfg, x - u[0] * SHORT_BY, y - u[1] * SHORT_BY, c), target=c)
        ctx.record_transfers(before, tofu)
        ctx.lose_food(*FELL_OFF)
        return landed_short(c)
    missed = 0
    if course.way == PART_MISS and ld is not None and len(before) >= 2:  # an injected fault: part of it misses
        ctx.lose_food(*miss_spill(c))
        missed = ctx.miss(c, missed_share(len(before)))
        before = ctx.spoon_load()
    elif course.way == PART_MISS:  # fewer than two balls on the spoon cannot partly miss: no fault struck
        ctx.unstruck()
    ctx.lose_food("on the table", f"it missed the {c} bowl")
    ctx.follow(path(ctx.cfg, x, y, c), target=c)
    into = ctx.record_transfers(before, tofu)
    ctx.lose_food(*FELL_OFF)
    if c not in into:
        return f"the food missed the {c} bowl"
    if missed:
        return partly_missed(ld.topping, ld.source, c, missed)
    return dropped(ld.topping, ld.source, c)
