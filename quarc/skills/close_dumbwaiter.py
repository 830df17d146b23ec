"""``close_dumbwaiter``: take the open door's handle and swing it shut."""

from __future__ import annotations

from quarc.sim.config import SceneConfig
from quarc.skills.open_dumbwaiter import swing
from quarc.skills.path import SkillPath


def path(cfg: SceneConfig) -> SkillPath:
    return swing(cfg, cfg.door_open_angle, 0.0, "close_dumbwaiter")


def run(w, aff, skill):
    from quarc.skills.open_dumbwaiter import run_door

    return run_door(w, aff, "close")
