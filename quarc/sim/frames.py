"""Small rigid-body helpers in plain Python (no NumPy): quaternions (w, x, y, z), rotations.

Conventions used by every skill:

- the *hand* frame is the Panda's ``end_effector`` site: +z points out of the fingers, the
  fingers close along +y; "pointing down with yaw psi" means +z = world -z and +x = (cos psi,
  sin psi, 0);
- the *spoon* frame: origin at the grip, +x from the grip towards the tray, +z up when the tray
  is level. The fingers hold it turned half a turn about the hand's y axis, 4.5 cm below the site,
  so that the spoon's +x is the hand's -x;
- the *tray* frame: the spoon frame moved to the centre of the tray's floor.
"""

from __future__ import annotations

import math

Vec = tuple[float, float, float]
Quat = tuple[float, float, float, float]

IDENTITY: Quat = (1.0, 0.0, 0.0, 0.0)


def qmul(a: Quat, b: Quat) -> Quat:
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw)


def qconj(q: Quat) -> Quat:
    return (q[0], -q[1], -q[2], -q[3])


def qnorm(q: Quat) -> Quat:
    n = math.sqrt(sum(c * c for c in q)) or 1.0
    return tuple(c / n for c in q)  # type: ignore[return-value]


def axis_angle(axis: Vec, angle: float) -> Quat:
    n = math.sqrt(sum(c * c for c in axis)) or 1.0
    s = math.sin(angle / 2) / n
    return (math.cos(angle / 2), axis[0] * s, axis[1] * s, axis[2] * s)


def rotate(q: Quat, v: Vec) -> Vec:
    """``q`` applied to the vector ``v``."""
    w, x, y, z = qmul(qmul(q, (0.0, *v)), qconj(q))
    return (x, y, z)


def add(a: Vec, b: Vec) -> Vec:
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


def sub(a: Vec, b: Vec) -> Vec:
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def scale(a: Vec, s: float) -> Vec:
    return (a[0] * s, a[1] * s, a[2] * s)


def hand_down(yaw: float) -> Quat:
    """The hand pointing straight down, its +x at ``yaw`` (radians) about world +z."""
    return (0.0, math.cos(yaw / 2), math.sin(yaw / 2), 0.0)


#: The spoon frame in the hand frame: half a turn about the hand's y axis.
SPOON_IN_HAND: Quat = (0.0, 0.0, 1.0, 0.0)


def level_spoon(heading: float) -> Quat:
    """The spoon level (+z up), its +x (towards the tray) at ``heading`` about world +z."""
    return axis_angle((0.0, 0.0, 1.0), heading)


def tilt_spoon(q: Quat, angle: float) -> Quat:
    """``q`` turned about the spoon's own y axis; a positive ``angle`` lowers the tip (+x)."""
    return qmul(q, axis_angle((0.0, 1.0, 0.0), angle))


def heading_of(x: float, y: float) -> float:
    return math.atan2(y, x)


def slerp(a: Quat, b: Quat, t: float) -> Quat:
    d = sum(p * q for p, q in zip(a, b))
    if d < 0:
        b, d = tuple(-c for c in b), -d  # type: ignore[assignment]
    if d > 0.9995:
        return qnorm(tuple(p + t * (q - p) for p, q in zip(a, b)))  # type: ignore[arg-type]
    th = math.acos(d)
    s = math.sin(th)
    wa, wb = math.sin((1 - t) * th) / s, math.sin(t * th) / s
    return tuple(wa * p + wb * q for p, q in zip(a, b))  # type: ignore[return-value]


def angle_between(a: Quat, b: Quat) -> float:
    d = abs(sum(p * q for p, q in zip(a, b)))
    return 2 * math.acos(min(1.0, d))
