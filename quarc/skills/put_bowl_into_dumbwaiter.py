"""``put_bowl_into_dumbwaiter``: carry the bowl the hand is at into the open dumbwaiter.

The bowl is taken by its near rim and lifted as for a pull, carried to the front of the
opening while the hand turns round to trail behind it, pushed into the shaft and set on the
lift's platform. With the door closed, the bowl runs into the door and tips over.
"""

from __future__ import annotations

import math

from quarc.sim.config import SceneConfig
from quarc.skills.common import SAFE_HEIGHT, hand_wp, rim_take, travel_time
from quarc.skills.context import SkillContext, knock, knock_carried
from quarc.skills.path import OPEN, Event, SkillPath
from quarc.tasks import skills as S
from quarc.world.specs.base import Course, Situation
from quarc.world.specs.put_bowl_into_dumbwaiter import CLOSED_DOOR, INTO_DOOR, inside, tipped_over

SKILL = S.PUT_BOWL_INTO_DUMBWAITER
FRONT_Y = 0.34  # bowl centre in front of the opening before it goes in
PLACE_BACK = 0.0  # bowl centre this far in front of the shaft's centre


def place_xy(cfg: SceneConfig) -> tuple[float, float]:
    dx, dy = cfg.dumbwaiter_xy
    return (dx, dy - PLACE_BACK)


def path(cfg: SceneConfig, x: float, y: float, color: str | None = None) -> SkillPath:
    take, g, yaw0 = rim_take(cfg, x, y)
    up = take[-1].pose.pos
    r = math.hypot(g[0] - x, g[1] - y)
    u0 = math.atan2(y - g[1], x - g[0])  # from the hand to the bowl centre
    turn = math.atan2(math.sin(math.pi / 2 - u0), math.cos(math.pi / 2 - u0))
    yaw1 = yaw0 + turn  # the hand behind the bowl, on its -y side
    px, py = place_xy(cfg)
    zl = up[2]
    safe = cfg.table_top + SAFE_HEIGHT
    front = (px, FRONT_Y - r, zl)
    inside_ = (px, py - r, zl)
    on_lift = (px, py - r, g[2] + 0.004)
    wps = take + (
        hand_wp(front, yaw1, max(1.0, travel_time(up, front) * 1.4), label="to the opening"),
        hand_wp(inside_, yaw1, 1.2, label="in"),
        hand_wp(on_lift, yaw1, 0.5, label="lower"),
        hand_wp(on_lift, yaw1, 0.4, gripper=OPEN, event=Event.RELEASE_BOWL, label="release"),
        hand_wp((px, FRONT_Y - r - 0.05, on_lift[2] + 0.02), yaw1, 1.0, label="out", check=False),
        hand_wp((px, FRONT_Y - r - 0.05, safe), yaw1, 0.5, label="rise", check=False),
    )
    return SkillPath(SKILL, wps, target=color)


def reach_path(cfg: SceneConfig, x: float, y: float) -> SkillPath:
    return path(cfg, x, y)


def run(ctx: SkillContext, sit: Situation, course: Course) -> str:
    c = sit.target.color
    x, y = ctx.bowl_xy(c)
    if course.way == CLOSED_DOOR:
        ctx.follow(path(ctx.cfg, x, y, c), target=c, strike=knock_carried(INTO_DOOR))
        return tipped_over(c)
    ctx.follow(path(ctx.cfg, x, y, c), target=c, strike=knock(f"the carried {c} bowl ran into it"))
    ctx.place_hand(None)
    if ctx.state.dumbwaiter == c:
        return inside(c)
    return f"the {c} bowl did not end up in the dumbwaiter"
