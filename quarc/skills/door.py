"""The dumbwaiter door, for ``open_dumbwaiter`` and ``close_dumbwaiter``: the handle's arc about
the hinge, the path that swings the door from one angle to another, and running it.

The handle is a bar on the door's outer face near its free edge; the hand takes it from above
and follows the handle's arc while the door turns. The door's sweep (a quarter disc of the
door's width about the hinge) is where a bowl is hit (:func:`quarc.robot.reach.IKLayout.blocks_door`).
"""

from __future__ import annotations

import math

from quarc.sim.config import SceneConfig
from quarc.skills.common import SAFE_HEIGHT, hand_wp
from quarc.skills.context import SkillContext, knock
from quarc.skills.path import CLOSED, OPEN, Event, SkillPath
from quarc.world.specs.common import door_swung, knocked_over

ARC_STEPS = 6


def handle_at(cfg: SceneConfig, angle: float) -> tuple[float, float, float]:
    """The handle's centre with the door turned ``angle`` (0 closed, pi/2 open)."""
    hx, hy = cfg.hinge_xy
    rx = -cfg.door_width + cfg.handle_offset
    ry = -cfg.door_thickness - cfg.handle_standoff
    c, s = math.cos(angle), math.sin(angle)
    return (hx + c * rx - s * ry, hy + s * rx + c * ry, cfg.table_top + cfg.handle_height)


def grip_at(cfg: SceneConfig, angle: float) -> tuple[tuple[float, float, float], float]:
    """Hand position and yaw holding the handle of a door turned ``angle``."""
    x, y, z = handle_at(cfg, angle)
    return (x, y, z + 0.05 - 0.012), angle  # fingertips 1.2 cm below the bar's axis; +x along the bar


def swing(cfg: SceneConfig, a0: float, a1: float, name: str) -> SkillPath:
    g0, yaw0 = grip_at(cfg, a0)
    safe = max(cfg.table_top + SAFE_HEIGHT, g0[2] + 0.08)
    wps = [hand_wp((g0[0], g0[1], safe), yaw0, 0.6, gripper=OPEN, label="hover"),
           hand_wp(g0, yaw0, 0.5, label="descend"),
           hand_wp(g0, yaw0, 0.4, gripper=CLOSED, event=Event.ATTACH_DOOR, label="close")]
    for i in range(1, ARC_STEPS + 1):
        a = a0 + (a1 - a0) * i / ARC_STEPS
        g, yaw = grip_at(cfg, a)
        wps.append(hand_wp(g, yaw, 1.8 / ARC_STEPS, label="swing"))
    g1, yaw1 = grip_at(cfg, a1)
    wps += [hand_wp(g1, yaw1, 0.4, gripper=OPEN, event=Event.RELEASE_DOOR, label="open fingers"),
            hand_wp((g1[0], g1[1], safe), yaw1, 0.4, label="rise", check=False)]
    return SkillPath(name, tuple(wps))


def run_swing(ctx: SkillContext, path: SkillPath, opened: bool) -> str:
    """Swing the door along ``path`` (``opened``: it opens); a bowl in its way is knocked over."""
    text, cause = door_swung(opened)
    ctx.follow(path, strike=knock(cause))
    ctx.place_hand(None)
    return text + knocked_over(ctx.struck())
