"""``put_bowl_into_dumbwaiter``: carry the bowl the hand is at into the open dumbwaiter.

The bowl is taken by its near rim and lifted as for a pull, carried to the front of the
opening while the hand turns round to trail behind it, pushed into the shaft and set on the
lift's platform. With the door closed, the bowl runs into the door (the world tips it over).
"""

from __future__ import annotations

import math

from quarc.sim.config import SceneConfig
from quarc.skills.common import SAFE_HEIGHT, hand_wp, rim_grasp, travel_time
from quarc.skills.path import CLOSED, OPEN, SkillPath
from quarc.skills.pull_bowl_closer import LIFT

FRONT_Y = 0.34  # bowl centre in front of the opening before it goes in
PLACE_BACK = 0.0  # bowl centre this far in front of the shaft's centre


def place_xy(cfg: SceneConfig) -> tuple[float, float]:
    dx, dy = cfg.dumbwaiter_xy
    return (dx, dy - PLACE_BACK)


def path(cfg: SceneConfig, x: float, y: float, color: str | None = None) -> SkillPath:
    g, yaw0 = rim_grasp(cfg, x, y)
    r = math.hypot(g[0] - x, g[1] - y)
    u0 = math.atan2(y - g[1], x - g[0])  # from the hand to the bowl centre
    turn = math.atan2(math.sin(math.pi / 2 - u0), math.cos(math.pi / 2 - u0))
    yaw1 = yaw0 + turn  # the hand behind the bowl, on its -y side
    px, py = place_xy(cfg)
    zl = g[2] + LIFT
    safe = cfg.table_top + SAFE_HEIGHT
    front = (px, FRONT_Y - r, zl)
    inside = (px, py - r, zl)
    on_lift = (px, py - r, g[2] + 0.004)
    up = (g[0], g[1], zl)
    wps = (
        hand_wp((g[0], g[1], safe), yaw0, 0.6, gripper=OPEN, label="hover"),
        hand_wp(g, yaw0, 0.6, label="descend"),
        hand_wp(g, yaw0, 0.4, gripper=CLOSED, event="attach_bowl", label="close"),
        hand_wp(up, yaw0, 0.5, label="lift"),
        hand_wp(front, yaw1, max(1.0, travel_time(up, front) * 1.4), label="to the opening"),
        hand_wp(inside, yaw1, 1.2, label="in"),
        hand_wp(on_lift, yaw1, 0.5, label="lower"),
        hand_wp(on_lift, yaw1, 0.4, gripper=OPEN, event="release_bowl", label="release"),
        hand_wp((px, FRONT_Y - r - 0.05, on_lift[2] + 0.02), yaw1, 1.0, label="out", check=False),
        hand_wp((px, FRONT_Y - r - 0.05, safe), yaw1, 0.5, label="rise", check=False),
    )
    return SkillPath("put_bowl_into_dumbwaiter", wps, target=color)


def run(w, aff, skill):
    from quarc.skills.common import nothing
    from quarc.world import predicates as P
    from quarc.world.state import HAND

    s = w.state
    preds = {f.predicate for f in aff.failures}
    tgt = P.target(s)
    if s.spoon == HAND:
        return nothing("the gripper holds the spoon")
    if tgt is None:
        return nothing("the hand is not at a bowl")
    if "reachable" in preds:
        return nothing(f"the {tgt.color} bowl is out of reach")
    if s.lift_started:
        return nothing("the dumbwaiter has already gone up")
    if s.dumbwaiter is not None:
        return nothing(f"the dumbwaiter already holds the {s.dumbwaiter} bowl")
    c = tgt.color
    x, y = w.bowl_xy(c)
    if not s.door_open:
        w.follow(path(w.cfg, x, y, c), target=c, strike=("knock-carried", "it was carried into the closed dumbwaiter door"))
        return f"the {c} bowl hit the closed door and tipped over", False
    w.follow(path(w.cfg, x, y, c), target=c, strike=("knock", f"the carried {c} bowl ran into it"))
    w.hand_at = None
    if w.state.dumbwaiter == c:
        return f"the {c} bowl is in the dumbwaiter", False
    return f"the {c} bowl did not end up in the dumbwaiter", False
