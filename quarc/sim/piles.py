"""Where the balls of a bowl sit: a close-packed pile, filled from the floor up and from the
middle out (the v1 files' pile position is always the centre cell).

Positions are in the bowl's frame (origin at the centre of its underside, +z up), metres.
Layers are hexagonal, each offset into the hollows of the one below, and stay clear of the
flared wall; a pile of ``n`` balls is the first ``n`` slots, so 3 balls sit in the middle of
the floor and 133 fill two and a half layers. In ``fast`` mode the balls stay at these
slots; in ``full`` mode the pile is the initial condition and physics takes over.
"""

from __future__ import annotations

import math
from functools import lru_cache

from quarc.sim.config import BowlGeometry

GAP = 0.0004  # between neighbouring balls in a layer


@lru_cache(maxsize=None)
def slots(bowl: BowlGeometry, radius: float, floor: float = 0.0) -> tuple[tuple[float, float, float], ...]:
    """Every slot of a bowl, in filling order; ``floor`` raises the bottom layer (tofu)."""
    d = 2 * radius + GAP
    dz = d * math.sqrt(2.0 / 3.0)
    out: list[tuple[float, float, float]] = []
    layer = 0
    z = bowl.base + floor + radius + 0.0003
    top = bowl.height + bowl.wall_lift - radius
    while z <= top:
        limit = bowl.inner_radius(z) - radius - 0.001
        ox = (d / 2) * (layer % 3 == 1) + 0.0 * (layer % 3 == 2)
        oy = (d / (2 * math.sqrt(3))) * (layer % 3 == 1) + (d / math.sqrt(3)) * (layer % 3 == 2)
        pts = []
        n = int(limit / d) + 2
        for j in range(-n * 2, n * 2 + 1):
            for i in range(-n * 2, n * 2 + 1):
                x = (i + 0.5 * (j % 2)) * d + ox
                y = j * d * math.sqrt(3) / 2 + oy
                r = math.hypot(x, y)
                if r <= limit:
                    pts.append((round(r, 6), round(math.atan2(y, x), 6), x, y))
        pts.sort()
        out.extend((x, y, z) for _, _, x, y in pts)
        layer += 1
        z += dz
    return tuple(out)


def pile(bowl: BowlGeometry, radius: float, n: int, floor: float = 0.0) -> tuple[tuple[float, float, float], ...]:
    """The first ``n`` slots (all of them when ``n`` exceeds the capacity)."""
    s = slots(bowl, radius, floor)
    return s[:n]


def capacity(bowl: BowlGeometry, radius: float, floor: float = 0.0) -> int:
    return len(slots(bowl, radius, floor))
