"""Shared geometry of the skills' paths: heights, headings, the spoon's carrying pose, grasps.

Every skill path is a function of the scene configuration and of bowl positions only, so
that the reachability check (:mod:`quarc.robot.reach`) and the execution follow the same path.
"""

from __future__ import annotations

import math

from quarc.sim.config import SceneConfig
from quarc.sim.frames import Quat, Vec, hand_down, heading_of, level_spoon, tilt_spoon
from quarc.skills.path import CLOSED, HAND, OPEN, TRAY, Event, Pose, Waypoint

#: The tray is carried tilted this much, tip up, so that balls roll against its back wall.
CARRY_TILT = math.radians(-15.0)
#: ... and comes out of a bowl (scoop, stir) and goes over a bowl (drop) tilted this much.
SCOOP_TILT = math.radians(-15.0)
#: Hand height (above the table top) for moving between places: the tray's underside clears
#: every rim by 4 cm.
SAFE_HEIGHT = 0.26
#: A carried bowl is lifted this much: it clears every other rim by 1.6 cm.
LIFT = 0.08
#: Where food that falls off the spoon between the skills' own spills lands, and why.
FELL_OFF = ("on the table", "it fell off the spoon")
#: Speeds used to time the transit between skills.
LINEAR_SPEED = 0.30  # m/s
ANGULAR_SPEED = 1.5  # rad/s


def radial(x: float, y: float) -> tuple[Vec, Vec]:
    """Unit vectors at (x, y): ``u`` away from the robot base, ``v`` = z x u."""
    n = math.hypot(x, y) or 1.0
    u = (x / n, y / n, 0.0)
    return u, (-u[1], u[0], 0.0)


def at(x: float, y: float, z: float) -> Vec:
    return (x, y, z)


def offset(p: Vec, d: Vec, s: float, dz: float = 0.0) -> Vec:
    return (p[0] + d[0] * s, p[1] + d[1] * s, p[2] + dz)


def carry_quat(heading: float, tilt: float = CARRY_TILT) -> Quat:
    """The spoon pointing towards ``heading``, tilted tip up for carrying food."""
    return tilt_spoon(level_spoon(heading), tilt)


def towards_robot(x: float, y: float) -> float:
    """Heading from (x, y) towards the robot base."""
    return heading_of(-x, -y)


def rim_grasp(cfg: SceneConfig, x: float, y: float) -> tuple[Vec, float]:
    """Where the fingers take a bowl at (x, y): the point of its near rim, and the hand's yaw
    (fingers closing across the wall, i.e. along the radial direction)."""
    u, v = radial(x, y)
    r = cfg.bowl.rim_radius - cfg.bowl.wall / 2
    z = cfg.table_top + cfg.bowl.height + cfg.bowl.wall_lift - 0.022 + 0.05  # fingertips 2.2 cm below the rim
    p = (x - u[0] * r, y - u[1] * r, z)
    return p, heading_of(v[0], v[1])


def hand_wp(p: Vec, yaw: float, duration: float, **kw) -> Waypoint:
    return Waypoint(Pose(p, hand_down(yaw)), HAND, duration, **kw)


def tray_wp(p: Vec, q: Quat, duration: float, **kw) -> Waypoint:
    return Waypoint(Pose(p, q), TRAY, duration, **kw)


def travel_time(a: Vec, b: Vec, lo: float = 0.25) -> float:
    return max(lo, math.dist(a, b) / LINEAR_SPEED)


def rim_take(cfg: SceneConfig, x: float, y: float) -> tuple[tuple[Waypoint, ...], Vec, float]:
    """Taking the bowl at (x, y) by its near rim and lifting it ``LIFT``: the waypoints (hover,
    descend, close: the bowl is attached, lift), the grasp point and the hand's yaw."""
    g, yaw = rim_grasp(cfg, x, y)
    safe = cfg.table_top + SAFE_HEIGHT
    up = (g[0], g[1], g[2] + LIFT)
    wps = (
        hand_wp((g[0], g[1], safe), yaw, 0.6, gripper=OPEN, label="hover"),
        hand_wp(g, yaw, 0.6, label="descend"),
        hand_wp(g, yaw, 0.4, gripper=CLOSED, event=Event.ATTACH_BOWL, label="close"),
        hand_wp(up, yaw, 0.5, label="lift"),
    )
    return wps, g, yaw
