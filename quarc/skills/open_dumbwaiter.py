"""``open_dumbwaiter``: take the door handle and swing the door open through 90 degrees.

The handle is a bar on the door's outer face near its free edge; the hand takes it from
above, and follows the handle's arc about the hinge while the door turns towards the robot.
The door's sweep (a quarter disc of the door's width about the hinge) is where a bowl is hit
(:func:`quarc.sim.reach.IKLayout.blocks_door`).
"""

from __future__ import annotations

import math

from quarc.sim.config import SceneConfig
from quarc.skills.common import SAFE_HEIGHT, hand_wp
from quarc.skills.path import CLOSED, OPEN, SkillPath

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
           hand_wp(g0, yaw0, 0.4, gripper=CLOSED, event="attach_door", label="close")]
    for i in range(1, ARC_STEPS + 1):
        a = a0 + (a1 - a0) * i / ARC_STEPS
        g, yaw = grip_at(cfg, a)
        wps.append(hand_wp(g, yaw, 1.8 / ARC_STEPS, label="swing"))
    g1, yaw1 = grip_at(cfg, a1)
    wps += [hand_wp(g1, yaw1, 0.4, gripper=OPEN, event="release_door", label="open fingers"),
            hand_wp((g1[0], g1[1], safe), yaw1, 0.4, label="rise", check=False)]
    return SkillPath(name, tuple(wps))


def path(cfg: SceneConfig) -> SkillPath:
    return swing(cfg, 0.0, cfg.door_open_angle, "open_dumbwaiter")


def run_door(w, aff, op: str):
    from quarc.skills.common import knocked_words, nothing
    from quarc.world.state import HAND

    s = w.state
    w.ledger.door_ops.append(op)
    w._dirty = True
    if op == "open" and s.door_open:
        return nothing("the door is already open")
    if op == "close" and not s.door_open:
        return nothing("the door is already closed")
    if s.spoon == HAND:
        return nothing("the gripper holds the spoon and cannot take the handle")
    p = path(w.cfg) if op == "open" else _close_path(w.cfg)
    verb = "opened" if op == "open" else "closed"
    w.follow(p, strike=("knock", f"the dumbwaiter door hit it as it {verb}"))
    w.hand_at = None
    eff = f"the dumbwaiter door is {'open' if op == 'open' else 'closed'}"
    hit = knocked_words(w)
    if hit:
        eff += f"; it knocked over the {hit} bowl"
    return eff, False


def _close_path(cfg):
    from quarc.skills.close_dumbwaiter import path as close_path

    return close_path(cfg)


def run(w, aff, skill):
    return run_door(w, aff, "open")
