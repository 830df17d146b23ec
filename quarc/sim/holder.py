"""The tool holder and the spoon stored in it: the pocket's floor, where the stored spoon's tray
lies and how the spoon stands. The scene builds the holder from these and ``grasp_spoon`` /
``put_spoon_back`` (:mod:`quarc.skills`) take the spoon from and bring it to the same pose.

Pure Python: no MuJoCo, no NumPy.
"""

from __future__ import annotations

import math

from quarc.sim.config import SceneConfig
from quarc.sim.frames import level_spoon, rotate

STORED_HEADING = -math.pi / 2  # the stored spoon's tray points to -y, away from the table
HOLDER_FLOOR = 0.008  # the pocket's floor thickness


def stored_tray(cfg: SceneConfig) -> tuple[float, float, float]:
    """The tray floor centre of the stored spoon."""
    hx, hy = cfg.holder_xy
    return (hx, hy, cfg.table_top + HOLDER_FLOOR + cfg.spoon.thickness)


def stored_spoon_pose(cfg: SceneConfig) -> tuple[tuple[float, float, float], list[float]]:
    """The spoon frame's pose when it stands in the holder."""
    q = level_spoon(STORED_HEADING)
    tray = stored_tray(cfg)
    off = rotate(q, (cfg.spoon.tray_x, 0.0, -cfg.spoon.tray_z))
    return (tray[0] - off[0], tray[1] - off[1], tray[2] - off[2]), list(q)
