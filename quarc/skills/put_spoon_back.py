"""``put_spoon_back``: return the spoon to the tool holder.

The reverse of ``grasp_spoon``: the spoon comes down level beside the pocket, slides in along
-y, the fingers open (the spoon is held by the holder again) and the hand lifts away. With food
still on the spoon, it is first tipped out beside the holder, on the robot's side (a spill).
"""

from __future__ import annotations

import math

from quarc.sim.config import SceneConfig
from quarc.sim.frames import level_spoon, tilt_spoon
from quarc.skills.common import SAFE_HEIGHT, hand_wp, tray_wp
from quarc.skills.context import SkillContext, knock
from quarc.skills.grasp_spoon import HAND_YAW, grasp_hand
from quarc.skills.path import OPEN, Event, SkillPath
from quarc.tasks import skills as S
from quarc.world.specs.base import Course, Situation
from quarc.world.specs.common import HOLDER_HIT, knocked_over
from quarc.world.specs.put_spoon_back import FOOD_FELL, RETURNED, SPILL

SKILL = S.PUT_SPOON_BACK

DUMP_BACK = 0.09  # food is tipped out this far on the robot's side (-x) of the holder


def dump_spot(cfg: SceneConfig) -> tuple[float, float, float]:
    hx, hy = cfg.holder_xy
    return (hx - DUMP_BACK, hy + cfg.holder_slide, cfg.table_top + 0.07)


def path(cfg: SceneConfig, loaded: bool = False) -> SkillPath:
    g = grasp_hand(cfg)
    s = grasp_hand(cfg, cfg.holder_slide)
    safe = cfg.table_top + SAFE_HEIGHT
    wps = []
    if loaded:
        d = dump_spot(cfg)
        level = level_spoon(math.pi)
        wps += [tray_wp(d, level, 0.7, label="over the table"),
                tray_wp(d, tilt_spoon(level, math.radians(80)), 0.6, event=Event.DUMP, label="tip out"),
                tray_wp(d, level, 0.4, label="level")]
    wps += [
        hand_wp((s[0], s[1], safe), HAND_YAW, 0.7, label="above"),
        hand_wp(s, HAND_YAW, 0.6, label="descend"),
        hand_wp(g, HAND_YAW, 0.6, label="slide"),
        hand_wp(g, HAND_YAW, 0.4, gripper=OPEN, event=Event.STOW_SPOON, label="open"),
        hand_wp((g[0], g[1], safe), HAND_YAW, 0.5, label="lift", check=False),
    ]
    return SkillPath(SKILL, tuple(wps))


def run(ctx: SkillContext, sit: Situation, course: Course) -> str:
    loaded = sit.state.load is not None
    if loaded:
        ctx.lose_food(*SPILL)
    ctx.follow(path(ctx.cfg, loaded), strike=knock(HOLDER_HIT))
    ctx.lose_food("on the table", "it fell off the spoon")
    ctx.place_hand(None)
    return RETURNED + (FOOD_FELL if loaded else "") + knocked_over(ctx.struck(), "the arm")
