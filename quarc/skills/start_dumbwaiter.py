"""``start_dumbwaiter``: press the call button beside the shaft; the lift goes up."""

from __future__ import annotations

from quarc.sim.config import SceneConfig
from quarc.skills.common import SAFE_HEIGHT, hand_wp
from quarc.skills.path import CLOSED, SkillPath

PRESS = 0.012
LIFT_TIME = 2.0  # seconds the lift takes to go up


def button_top(cfg: SceneConfig) -> tuple[float, float, float]:
    x, y = cfg.button_xy
    return (x, y, cfg.table_top + cfg.button_height)


def path(cfg: SceneConfig) -> SkillPath:
    x, y, z = button_top(cfg)
    tip = z + 0.05  # fingertips on the button
    yaw = 0.0
    hover = max(cfg.table_top + SAFE_HEIGHT, tip + 0.08)
    wps = (
        hand_wp((x, y, hover), yaw, 0.6, gripper=CLOSED, label="hover"),
        hand_wp((x, y, tip), yaw, 0.4, label="touch"),
        hand_wp((x, y, tip - PRESS), yaw, 0.3, event="press", label="press"),
        hand_wp((x, y, hover), yaw, 0.4, label="release"),
        hand_wp((x - 0.12, y - 0.15, hover), yaw, LIFT_TIME, label="wait for the lift", check=False),
    )
    return SkillPath("start_dumbwaiter", wps)


def run(w, aff, skill):
    from quarc.skills.common import nothing

    s = w.state
    w.ledger.starts += 1
    w._dirty = True
    if s.lift_started:
        return nothing("the dumbwaiter has already been started")
    w.follow(path(w.cfg))
    w.hand_at = None
    what = f"with the {s.dumbwaiter} bowl" if s.dumbwaiter else "empty"
    return f"the dumbwaiter went up {what}", False
