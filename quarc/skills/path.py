"""A skill's plan as plain data: end-effector waypoints with timing, gripper targets and events.

A :class:`SkillPath` is what a skill module returns; :mod:`quarc.robot.executor` turns it into
joint targets with inverse kinematics and runs it in physics, and :mod:`quarc.robot.reach` asks
whether the arm can follow it at all. Nothing here imports MuJoCo or NumPy, so paths are easy to
assert on in tests.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum

from quarc.sim.frames import Quat, Vec, qconj, qmul, rotate, add, SPOON_IN_HAND

HAND = "hand"  # the Panda's end_effector site
TRAY = "tray"  # the centre of the spoon tray's floor (the spoon is in the hand)

OPEN = 0.04  # finger opening, metres per finger
CLOSED = 0.006  # fingers closed on a 12 mm grip, bar or wall (they touch nothing: welds hold)


class Event(StrEnum):
    """What a waypoint can trigger when it is reached (the MuJoCo world has a handler for each)."""

    ATTACH_SPOON = "attach_spoon"  # weld the spoon to the hand
    STOW_SPOON = "stow_spoon"  # weld the spoon to the tool holder, release it from the hand
    ATTACH_BOWL = "attach_bowl"  # weld the target bowl to the hand
    RELEASE_BOWL = "release_bowl"  # release the bowl
    ATTACH_DOOR = "attach_door"  # the fingers hold the door handle
    RELEASE_DOOR = "release_door"
    CAPTURE = "capture"  # fast mode: the balls under the tray ride on it
    POUR = "pour"  # fast mode: the balls on the tray fall into the bowl below
    DUMP = "dump"  # fast mode: the balls on the tray fall onto the table below
    PRESS = "press"  # the call button is pressed: the lift starts
    CONTACT_RIM = "contact_rim"  # a scoop that cannot reach: the spoon meets the near rim


@dataclass(frozen=True)
class Pose:
    pos: Vec
    quat: Quat  # orientation of the tool frame in the world, (w, x, y, z)


@dataclass(frozen=True)
class Waypoint:
    pose: Pose
    tool: str = HAND  # which frame ``pose`` places: HAND or TRAY
    duration: float = 0.5  # seconds to get here from the previous waypoint
    gripper: float | None = None  # finger target (OPEN ... CLOSED) during this segment
    event: Event | None = None  # fired on arrival
    label: str = ""
    check: bool = True  # part of the reachability check (False for e.g. the final retreat)


@dataclass(frozen=True)
class SkillPath:
    skill: str
    waypoints: tuple[Waypoint, ...]
    target: str | None = None  # the bowl the skill works on, if any
    notes: tuple[str, ...] = field(default=())

    @property
    def duration(self) -> float:
        return sum(w.duration for w in self.waypoints)

    def events(self) -> tuple[Event, ...]:
        return tuple(w.event for w in self.waypoints if w.event)

    def labels(self) -> tuple[str, ...]:
        return tuple(w.label for w in self.waypoints)


def spoon_of_hand(p: Vec, q: Quat, grip_depth: float) -> tuple[Vec, Quat]:
    """Where the spoon frame is when the hand is at ``(p, q)`` (the spoon held as designed): the
    inverse of :func:`hand_pose` up to the spoon frame."""
    return add(p, rotate(q, (0.0, 0.0, grip_depth))), qmul(q, SPOON_IN_HAND)


def hand_pose(wp: Waypoint, grip_depth: float, tray_offset: Vec) -> Pose:
    """The hand pose that puts ``wp.tool`` at ``wp.pose`` (the spoon held as designed)."""
    if wp.tool == HAND:
        return wp.pose
    q_spoon = wp.pose.quat
    p_spoon = add(wp.pose.pos, rotate(q_spoon, tuple(-c for c in tray_offset)))
    q_hand = qmul(q_spoon, qconj(SPOON_IN_HAND))
    p_hand = add(p_spoon, rotate(q_hand, (0.0, 0.0, -grip_depth)))
    return Pose(p_hand, q_hand)
