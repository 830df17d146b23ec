"""``grasp_spoon``: take the spoon out of the tool holder.

The spoon stands in a pocket open towards the table (+y), its tray on the pocket's floor and
its grip 12 cm above the table. The hand comes down onto the grip, closes, slides the spoon
``holder_slide`` out of the pocket along +y at pocket height, then lifts it and turns it into
the carrying pose. The slide is the low, swept part: a bowl standing where the tray and the
neck pass (towards the table from the holder) is hit (:func:`quarc.robot.reach.IKLayout.blocks_holder`).
"""

from __future__ import annotations

import math

from quarc.sim.config import SceneConfig
from quarc.sim.holder import stored_tray
from quarc.skills.common import SAFE_HEIGHT, carry_quat, hand_wp, towards_robot, tray_wp
from quarc.skills.context import SkillContext, knock
from quarc.skills.path import CLOSED, OPEN, Event, SkillPath
from quarc.tasks import skills as S
from quarc.world.specs.base import Course, Situation
from quarc.world.specs.common import HOLDER_HIT, knocked_over
from quarc.world.faults import SLIP
from quarc.world.specs.grasp_spoon import GRASPED, SLIPPED

SKILL = S.GRASP_SPOON
HAND_YAW = math.pi / 2  # the hand's +x is the spoon's -x


def grasp_hand(cfg: SceneConfig, slide: float = 0.0, lift: float = 0.0) -> tuple[float, float, float]:
    """The hand position holding the stored spoon, moved ``slide`` along +y and ``lift`` up."""
    tx, ty, tz = stored_tray(cfg)
    return (tx, ty + cfg.spoon.tray_x + slide, tz + cfg.spoon.tray_z + cfg.grip_depth + lift)


def path(cfg: SceneConfig) -> SkillPath:
    g = grasp_hand(cfg)
    s = grasp_hand(cfg, cfg.holder_slide)
    safe = cfg.table_top + SAFE_HEIGHT
    up = (s[0], s[1], safe)
    ready = (s[0] + 0.02, s[1] + 0.06, safe)
    wps = (
        hand_wp((g[0], g[1], safe), HAND_YAW, 0.7, gripper=OPEN, label="hover"),
        hand_wp(g, HAND_YAW, 0.6, label="descend"),
        hand_wp(g, HAND_YAW, 0.4, gripper=CLOSED, event=Event.ATTACH_SPOON, label="close"),
        hand_wp(s, HAND_YAW, 0.6, label="slide"),
        hand_wp(up, HAND_YAW, 0.5, label="lift"),
        tray_wp(_tray_under(cfg, ready), carry_quat(towards_robot(*ready[:2])), 0.6, label="ready", check=False),
    )
    return SkillPath(SKILL, wps)


def slip_path(cfg: SceneConfig) -> SkillPath:
    """An injected slip: the hand comes down onto the grip and closes, but the spoon slips out of
    the fingers (no weld), which open again; the hand rises with nothing and the spoon stays put."""
    g = grasp_hand(cfg)
    safe = cfg.table_top + SAFE_HEIGHT
    wps = (
        hand_wp((g[0], g[1], safe), HAND_YAW, 0.7, gripper=OPEN, label="hover"),
        hand_wp(g, HAND_YAW, 0.6, label="descend"),
        hand_wp(g, HAND_YAW, 0.4, gripper=CLOSED, label="close"),
        hand_wp(g, HAND_YAW, 0.3, gripper=OPEN, label="slip"),
        hand_wp((g[0], g[1], safe), HAND_YAW, 0.6, label="rise", check=False),
    )
    return SkillPath(SKILL, wps)


def _tray_under(cfg: SceneConfig, hand: tuple[float, float, float]) -> tuple[float, float, float]:
    """A tray position roughly below a hand position (for the carrying pose)."""
    return (hand[0] - 0.04, hand[1] - 0.02, hand[2] - cfg.grip_depth - cfg.spoon.tray_z)


def run(ctx: SkillContext, sit: Situation, course: Course) -> str:
    if course.way == SLIP:
        ctx.follow(slip_path(ctx.cfg), strike=knock(HOLDER_HIT))
        ctx.place_hand(None)
        return SLIPPED + knocked_over(ctx.struck(), "the arm")
    ctx.follow(path(ctx.cfg), strike=knock(HOLDER_HIT))
    ctx.place_hand(None)
    return GRASPED + knocked_over(ctx.struck(), "the arm")
