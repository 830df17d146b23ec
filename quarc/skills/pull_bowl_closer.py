"""``pull_bowl_closer``: take the bowl the hand is at by its near rim and bring it to the
staging spot in front of the robot.

The fingers straddle the near wall, close, lift the bowl 8 cm (clear of the other bowls' rims),
carry it so that its centre ends on the staging spot, set it down and let go.
"""

from __future__ import annotations

from quarc.sim.config import SceneConfig
from quarc.skills.common import SAFE_HEIGHT, hand_wp, rim_take, travel_time
from quarc.skills.context import SkillContext, knock
from quarc.skills.path import OPEN, Event, SkillPath
from quarc.tasks import skills as S
from quarc.world.specs.base import Course, Situation
from quarc.world.specs.common import knocked_over
from quarc.world.faults import SHORT_PULL, short_pull_point
from quarc.world.specs.pull_bowl_closer import pulled, stopped_short

SKILL = S.PULL_BOWL_CLOSER


def path(cfg: SceneConfig, x: float, y: float, color: str | None = None,
         to: tuple[float, float] | None = None) -> SkillPath:
    sx, sy = to or cfg.staging_xy
    take, g, yaw = rim_take(cfg, x, y)
    d = (sx - x, sy - y)
    safe = cfg.table_top + SAFE_HEIGHT
    up = take[-1].pose.pos
    there = (g[0] + d[0], g[1] + d[1], up[2])
    down = (there[0], there[1], g[2])
    wps = take + (
        hand_wp(there, yaw, travel_time(up, there, 0.5) * 1.4, label="carry"),
        hand_wp(down, yaw, 0.5, label="lower"),
        hand_wp(down, yaw, 0.4, gripper=OPEN, event=Event.RELEASE_BOWL, label="release"),
        hand_wp((down[0], down[1], safe), yaw, 0.5, label="rise", check=False),
    )
    return SkillPath(SKILL, wps, target=color)


def reach_path(cfg: SceneConfig, x: float, y: float) -> SkillPath:
    return path(cfg, x, y)


def run(ctx: SkillContext, sit: Situation, course: Course) -> str:
    c = sit.target.color
    text, cause = pulled(c)
    x, y = ctx.bowl_xy(c)
    if course.way == SHORT_PULL:  # an injected fault: the pull stops partway, on a free place
        ctx.follow(path(ctx.cfg, x, y, c, to=short_pull_point(sit)), target=c, strike=knock(cause))
        return stopped_short(c, *ctx.bowl_xy(c)) + knocked_over(ctx.struck())
    ctx.follow(path(ctx.cfg, x, y, c), target=c, strike=knock(cause))
    return text + knocked_over(ctx.struck())
