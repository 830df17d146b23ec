"""Moving food by script, in both physics modes: the far-scoop flick, an injected missed drop,
the tofu piece, and the places on the tray, the table and under the tray that the modes' own
food moves use (:mod:`quarc.sim.modes`: in ``fast`` mode a scoop captures balls onto the tray, a
pour puts them into a bowl or on the table, a knocked-over bowl's balls are laid on the table).

A scoop that cannot reach flicks the top of the pile onto the table in front of the bowl (the
spoon catches the near rim); the balls are set on the table, or just above it where the mode
lets physics drop them (``Balls.table_lift``). Tofu pudding is scooped as one piece, a
kinematic body.
"""

from __future__ import annotations

import math

import numpy as np

from quarc.sim.physics import SPOON_ANCHOR, WORLD_ANCHOR, Sim

FLICK = 8


def tray_places(sim: Sim) -> list[tuple[float, float, float]]:
    """Ball centres on the tray, in the tray frame: a layer of 3 x 2, then 2 on top."""
    r = sim.cfg.ball_radius
    d = 2 * r + 0.0006
    z0 = r + 0.0003
    first = [(x * d, y * d / 2, z0) for x in (-1, 0, 1) for y in (-1, 1)]
    second = [(x * d / 2, 0.0, z0 + d * 0.7) for x in (-1, 1)]
    return first + second


def table_spots(sim: Sim, centre, n: int, avoid=()) -> list[np.ndarray]:
    """``n`` ball positions on the table around ``centre`` (x, y), clear of every bowl."""
    cfg = sim.cfg
    r = cfg.ball_radius
    d = 2 * r + 0.001
    z = cfg.table_top + r + 0.0005
    (x0, x1), (y0, y1) = cfg.table_x, cfg.table_y
    bowls = [sim.d.xpos[b.body][:2].copy() for b in sim.h.bowls]
    pts = []
    for j in range(-12, 13):
        for i in range(-12, 13):
            x = centre[0] + (i + 0.5 * (j % 2)) * d
            y = centre[1] + j * d * math.sqrt(3) / 2
            if not (x0 + r < x < x1 - r and y0 + r < y < y1 - r):
                continue
            if any(math.hypot(x - b[0], y - b[1]) < cfg.bowl.rim_radius + r + 0.004 for b in bowls):
                continue
            if any(math.hypot(x - a[0], y - a[1]) < d for a in avoid):
                continue
            pts.append((math.hypot(x - centre[0], y - centre[1]), x, y))
    pts.sort()
    return [np.array([x, y, z]) for _, x, y in pts[:n]]


def bowl_under(sim: Sim, point) -> int | None:
    """The bowl (upright, on the table or the lift) whose opening is under ``point``."""
    best = None
    for k, b in enumerate(sim.h.bowls):
        if sim.bowl_tilt(k) > math.radians(45):
            continue
        c = sim.d.xpos[b.body]
        dist = math.hypot(point[0] - c[0], point[1] - c[1])
        if dist < sim.cfg.bowl.rim_radius - 0.012 and (best is None or dist < best[0]):
            best = (dist, k)
    return None if best is None else best[1]


def miss(sim: Sim, balls: list[int], k: int) -> None:
    """Balls of the spoon land on the table in front of bowl ``k`` (an injected partly missed drop)."""
    if not balls:
        return
    c = sim.d.xpos[sim.h.bowls[k].body]
    n = math.hypot(c[0], c[1]) or 1.0
    front = (c[0] - c[0] / n * 0.12, c[1] - c[1] / n * 0.12)
    for i, p in zip(balls, table_spots(sim, front, len(balls))):
        sim.place_ball(i, p + np.array([0, 0, sim.balls.table_lift]), WORLD_ANCHOR)


def flick(sim: Sim, k: int, ball_bowl: np.ndarray) -> list[int]:
    """The spoon catches the near rim of bowl ``k``: the top of its pile lands on the table in
    front of it. ``ball_bowl``: the current container of every ball."""
    sel = np.flatnonzero(ball_bowl == k)
    if not sel.size:
        return []
    P = sim.ball_positions()
    top = sel[np.argsort(-P[sel, 2], kind="stable")][:FLICK]
    c = sim.d.xpos[sim.h.bowls[k].body]
    n = math.hypot(c[0], c[1]) or 1.0
    front = (c[0] - c[0] / n * 0.13, c[1] - c[1] / n * 0.13)
    spots = table_spots(sim, front, len(top))
    for i, p in zip(top, spots):
        sim.place_ball(int(i), p + np.array([0, 0, sim.balls.table_lift]), WORLD_ANCHOR)
    return [int(i) for i in top]


class TofuPiece:
    """A spoonful of tofu pudding: one kinematic piece, hidden until a tofu bowl is scooped."""

    HIDDEN = np.array([0.0, 0.0, -1.0])

    def __init__(self, sim: Sim, mocap: int):
        self.sim, self.mocap = sim, mocap
        self.reset()

    def reset(self) -> None:
        self.anchor: int | None = None  # None hidden, SPOON_ANCHOR, bowl index, WORLD_ANCHOR
        self.local = self.HIDDEN.copy()
        self.source: str | None = None
        self.sim.d.mocap_pos[self.mocap] = self.HIDDEN

    def on_spoon(self) -> bool:
        return self.anchor == SPOON_ANCHOR

    def to_spoon(self, source: str) -> None:
        self.anchor, self.source = SPOON_ANCHOR, source
        self.local = np.array([0.0, 0.0, 0.008])
        self.update()

    def to_bowl(self, k: int) -> None:
        sim = self.sim
        b = sim.h.bowls[k]
        self.anchor = k
        self.local = np.array([0.0, 0.0, sim.cfg.bowl.base + (sim.cfg.bowl.tofu_height if b.tofu else 0.0) + 0.009])
        self.update()

    def to_table(self, p) -> None:
        self.anchor = WORLD_ANCHOR
        self.local = np.array([p[0], p[1], self.sim.cfg.table_top + 0.009])
        self.update()

    def update(self) -> None:
        sim = self.sim
        if self.anchor is None:
            p = self.HIDDEN
        elif self.anchor == SPOON_ANCHOR:
            tp, R = sim.tray_frame()
            p = tp + R @ self.local
        elif self.anchor == WORLD_ANCHOR:
            p = self.local
        else:
            b = sim.h.bowls[self.anchor]
            p = sim.d.xpos[b.body] + sim.d.xmat[b.body].reshape(3, 3) @ self.local
        sim.d.mocap_pos[self.mocap] = p
