"""``pull_bowl_closer``: take the bowl the hand is at by its near rim and bring it to the
staging spot in front of the robot.

The fingers straddle the near wall, close, lift the bowl 8 cm (clear of the other bowls' rims),
carry it so that its centre ends on the staging spot, set it down and let go.
"""

from __future__ import annotations

from quarc.sim.config import SceneConfig
from quarc.skills.common import SAFE_HEIGHT, hand_wp, rim_grasp, travel_time
from quarc.skills.path import CLOSED, OPEN, SkillPath

LIFT = 0.08  # the carried bowl clears every other rim by 1.6 cm


def path(cfg: SceneConfig, x: float, y: float, color: str | None = None,
         to: tuple[float, float] | None = None) -> SkillPath:
    sx, sy = to or cfg.staging_xy
    g, yaw = rim_grasp(cfg, x, y)
    d = (sx - x, sy - y)
    safe = cfg.table_top + SAFE_HEIGHT
    up = (g[0], g[1], g[2] + LIFT)
    there = (g[0] + d[0], g[1] + d[1], g[2] + LIFT)
    down = (there[0], there[1], g[2])
    wps = (
        hand_wp((g[0], g[1], safe), yaw, 0.6, gripper=OPEN, label="hover"),
        hand_wp(g, yaw, 0.6, label="descend"),
        hand_wp(g, yaw, 0.4, gripper=CLOSED, event="attach_bowl", label="close"),
        hand_wp(up, yaw, 0.5, label="lift"),
        hand_wp(there, yaw, travel_time(up, there, 0.5) * 1.4, label="carry"),
        hand_wp(down, yaw, 0.5, label="lower"),
        hand_wp(down, yaw, 0.4, gripper=OPEN, event="release_bowl", label="release"),
        hand_wp((down[0], down[1], safe), yaw, 0.5, label="rise", check=False),
    )
    return SkillPath("pull_bowl_closer", wps, target=color)


def run(w, aff, skill):
    from quarc.skills.common import knocked_words, nothing
    from quarc.world import predicates as P
    from quarc.world.state import HAND

    s = w.state
    preds = {f.predicate for f in aff.failures}
    tgt = P.target(s)
    if s.spoon == HAND:
        return nothing("the gripper holds the spoon and cannot take the rim")
    if tgt is None:
        return nothing("the hand is not at a bowl")
    if "reachable" in preds:
        return nothing(f"the {tgt.color} bowl is out of reach")
    x, y = w.bowl_xy(tgt.color)
    w.follow(path(w.cfg, x, y, tgt.color), target=tgt.color,
             strike=("knock", f"the pulled {tgt.color} bowl ran into it"))
    eff = f"the {tgt.color} bowl is in the middle of the table"
    hit = knocked_words(w)
    if hit:
        eff += f"; it knocked over the {hit} bowl"
    return eff, False
