"""``move_to_<color>_bowl``: bring the hand (and the spoon, if held) above a bowl.

The hand hovers above the bowl's near side at the safe height, pointing down; a held spoon is
carried tilted tip up, its tray between the hand and the robot.
"""

from __future__ import annotations

from quarc.sim.config import SceneConfig
from quarc.sim.frames import heading_of
from quarc.skills.common import SAFE_HEIGHT, carry_quat, hand_wp, radial, towards_robot, tray_wp
from quarc.skills.context import SkillContext
from quarc.skills.path import SkillPath
from quarc.tasks import skills as S
from quarc.world.specs.base import Course, Situation
from quarc.world.specs.move_to_bowl import arrived
from quarc.world.state import HAND

SKILL = S.MOVE_TO_BOWL

HOVER_BACK = 0.04  # the hand hovers this far on the robot's side of the bowl centre
HOVER_BACK_SPOON = 0.10  # ... farther holding the spoon (its carrying tilt costs reach)


def hover(cfg: SceneConfig, x: float, y: float, spoon: bool, duration: float = 0.6):
    u, _ = radial(x, y)
    z = cfg.table_top + SAFE_HEIGHT
    if not spoon:
        return hand_wp((x - u[0] * HOVER_BACK, y - u[1] * HOVER_BACK, z), heading_of(u[0], u[1]), duration, label="hover")
    # the tray sits tray_x in front of the grip and tray_z + grip_depth below the hand
    back = HOVER_BACK_SPOON + cfg.spoon.tray_x
    zt = z - cfg.grip_depth - cfg.spoon.tray_z
    return tray_wp((x - u[0] * back, y - u[1] * back, zt), carry_quat(towards_robot(x, y)), duration, label="hover")


def path(cfg: SceneConfig, x: float, y: float, spoon: bool = False, color: str | None = None) -> SkillPath:
    return SkillPath("move_to_bowl", (hover(cfg, x, y, spoon),), target=color)


def reach_path(cfg: SceneConfig, x: float, y: float) -> SkillPath:
    """The path whose reach decides whether the hand can go to a bowl at (x, y): the empty hand's."""
    return path(cfg, x, y, spoon=False)


def run(ctx: SkillContext, sit: Situation, course: Course) -> str:
    color = S.move_target(sit.skill)
    x, y = ctx.bowl_xy(color)
    ctx.follow(path(ctx.cfg, x, y, spoon=ctx.state.spoon == HAND, color=color), target=color)
    ctx.place_hand(color)
    return arrived(color)
