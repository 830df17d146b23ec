"""Geometry of the QuARC table: fixed furniture, the swept zones of the skills, and reach.

World frame: robot base at the origin, +x across the table away from the robot, +y to the
robot's left, metres. The numbers are those of the original scene, placed so that the
boundaries implied by the v1 reference answers hold (``docs/WORLD.md`` gives the evidence):

- scooping (and stirring) needs the bowl centre within 0.70 m of the base (bowls scooped
  directly are at most 0.613 m away; every bowl the Reachability answers pull first is at
  least 0.712 m away);
- dropping needs at most 0.78 m (the farthest bowl dropped into directly is 0.712 m away);
- moving to, pulling or lifting a bowl needs at most 0.85 m (the hand alone, pointing down);
- a bowl whose centre is within 0.15 m of the tool holder blocks the spoon (pulled bowls are
  0.114-0.128 m away, bowls left in place at least 0.164 m);
- the dumbwaiter door is 0.30 m wide, hinged on a vertical axis at (0.65, 0.47) on the
  cabinet's far edge; it swings open towards the robot through a quarter disc, and any bowl
  that overlaps that disc is hit (every bowl the answers pull away from the door overlaps it,
  every bowl left in place in a door task is at least 0.2 m clear);
- ``pull_bowl_closer`` drags the bowl to the staging spot (0.58, 0.01), in front of the robot;
  at (0.53, 0.04) it would overlap the blue bowl of ``distance/1-3``. The spot is occupied
  when another bowl's centre is within 0.15 m of it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from quarc.tasks import skills as S


def _default_reach() -> dict[str, tuple[float, float]]:
    return {
        S.SCOOP: (0.25, 0.70),
        S.STIR: (0.25, 0.70),
        S.DROP_FOOD: (0.25, 0.78),
        S.MOVE_TO_BOWL: (0.20, 0.85),
        S.PULL_BOWL_CLOSER: (0.20, 0.85),
        S.PUT_BOWL_INTO_DUMBWAITER: (0.20, 0.85),
    }


@dataclass(frozen=True)
class Layout:
    bowl_radius: float = 0.07
    holder_xy: tuple[float, float] = (0.41, -0.36)
    holder_block_radius: float = 0.15
    dumbwaiter_xy: tuple[float, float] = (0.50, 0.62)
    door_hinge_xy: tuple[float, float] = (0.65, 0.47)
    door_width: float = 0.30
    staging_xy: tuple[float, float] = (0.58, 0.01)
    staging_clearance: float = 0.15
    #: skill -> (min, max) distance in metres of the bowl centre from the robot base
    reach: dict[str, tuple[float, float]] = field(default_factory=_default_reach)

    def reach_of(self, skill: str) -> tuple[float, float]:
        """(min, max) distance for ``skill``; skills without a bowl of their own: the hand's."""
        return self.reach.get(S.kind(skill), self.reach[S.MOVE_TO_BOWL])

    def reachable(self, skill: str, x: float, y: float) -> bool:
        """Whether ``skill`` can be done at a bowl centred at (x, y)."""
        lo, hi = self.reach_of(skill)
        return lo <= math.hypot(x, y) <= hi

    def holder_distance(self, x: float, y: float) -> float:
        return math.hypot(x - self.holder_xy[0], y - self.holder_xy[1])

    def blocks_holder(self, x: float, y: float) -> bool:
        return self.holder_distance(x, y) < self.holder_block_radius

    def door_clearance(self, x: float, y: float) -> float:
        """Distance from a bowl's rim to the area the door sweeps (negative when they overlap)."""
        return _distance_to_quarter_disc(x, y, self.door_hinge_xy, self.door_width) - self.bowl_radius

    def blocks_door(self, x: float, y: float) -> bool:
        return self.door_clearance(x, y) < 0.0

    def staging_distance(self, x: float, y: float) -> float:
        return math.hypot(x - self.staging_xy[0], y - self.staging_xy[1])


DEFAULT_LAYOUT = Layout()


def _distance_to_quarter_disc(px: float, py: float, hinge: tuple[float, float], radius: float) -> float:
    """Distance from (px, py) to the quarter disc at ``hinge`` spanning the -x to -y directions."""
    hx, hy = hinge
    dx, dy = px - hx, py - hy
    d = math.hypot(dx, dy)
    if dx <= 0 and dy <= 0:  # inside the sector's angle
        return max(0.0, d - radius)

    def seg(ux: float, uy: float) -> float:  # distance to the segment hinge -> hinge + radius*u
        t = max(0.0, min(radius, dx * ux + dy * uy))
        return math.hypot(dx - t * ux, dy - t * uy)

    return min(seg(-1.0, 0.0), seg(0.0, -1.0))
