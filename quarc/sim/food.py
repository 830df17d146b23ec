"""Moving food by script: the balls of ``fast`` mode, the far-scoop flick, the tofu piece.

``fast`` mode: a scoop *captures* the balls its tray sweeps through (at most ``SPOON_CAPACITY``)
onto fixed places on the tray; a pour puts the tray's balls into the free slots of the bowl
under the tray, or on the table under it when there is none; a knocked-over bowl's balls land on
the table where it fell.

Both modes: a scoop that cannot reach flicks the top of the pile onto the table in front of the
bowl (the spoon catches the near rim); in ``full`` mode the flicked balls are set just above the
table and physics lets them fall. Tofu pudding is scooped as one piece, a kinematic body.
"""

from __future__ import annotations

import math

import numpy as np

from quarc.sim.physics import SPOON_ANCHOR, WORLD_ANCHOR, Sim
from quarc.sim.piles import slots

SPOON_CAPACITY = 8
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


def free_slots(sim: Sim, k: int, n: int) -> list[np.ndarray]:
    """World positions of ``n`` free slots of bowl ``k`` (lowest first)."""
    cfg = sim.cfg
    b = sim.h.bowls[k]
    floor = cfg.bowl.tofu_height if b.tofu else 0.0
    cand = np.array(slots(cfg.bowl, cfg.ball_radius, floor))
    taken = sim.local[sim.anchor == k]
    if len(taken):
        dist = np.linalg.norm(cand[:, None, :] - taken[None, :, :], axis=2).min(axis=1)
        cand = cand[dist > 1.6 * cfg.ball_radius]
    cand = cand[:n]
    R = sim.d.xmat[b.body].reshape(3, 3)
    return [sim.d.xpos[b.body] + R @ c for c in cand]


# --- fast mode -----------------------------------------------------------------------------------
def capture(sim: Sim, k: int) -> list[int]:
    """Fast mode: balls of bowl ``k`` the tray has swept through ride on the tray."""
    if not sim.fast:
        return []
    sel = np.flatnonzero(sim.anchor == k)
    if not sel.size:
        return []
    tp, R = sim.tray_frame()
    P = sim.ball_positions()[sel]
    L = (P - tp) @ R  # in the tray frame: x along the tray (tip +x), sweep came along +x
    band = (np.abs(L[:, 1]) < sim.cfg.spoon.tray_width / 2 + 0.01) & (L[:, 0] > -0.03) & (L[:, 0] < 0.09)
    cand = sel[band]
    if not cand.size:
        return []
    order = np.argsort(np.linalg.norm(sim.ball_positions()[cand] - tp, axis=1))
    chosen = [int(i) for i in cand[order][:SPOON_CAPACITY]]
    places = tray_places(sim)
    for i, lp in zip(chosen, places):
        sim.place_ball(i, tp + R @ np.array(lp), SPOON_ANCHOR)
    return chosen


def pour(sim: Sim) -> tuple[int | None, list[int]]:
    """Fast mode: the tray's balls into the bowl under the tray's tip, else onto the table."""
    if not sim.fast:
        return None, []
    on = [int(i) for i in np.flatnonzero(sim.anchor == SPOON_ANCHOR)]
    if not on:
        return None, []
    tp, R = sim.tray_frame()
    tip = tp + R @ np.array([sim.cfg.spoon.tray_length / 2, 0.0, 0.0])
    k = bowl_under(sim, tip)
    if k is not None:
        spots = free_slots(sim, k, len(on))
        for i, p in zip(on, spots):
            sim.place_ball(i, p, k)
        rest = on[len(spots):]
        if not rest:
            return k, on
        on = rest
    for i, p in zip(on, table_spots(sim, tip[:2], len(on))):
        sim.place_ball(i, p, WORLD_ANCHOR)
    return k, on


def spill_bowl(sim: Sim, k: int, direction) -> list[int]:
    """Fast mode: the balls of a bowl that fell over lie on the table beyond its rim."""
    if not sim.fast:
        return []
    sel = [int(i) for i in np.flatnonzero(sim.anchor == k)]
    c = sim.d.xpos[sim.h.bowls[k].body]
    centre = (c[0] + direction[0] * 0.16, c[1] + direction[1] * 0.16)
    for i, p in zip(sel, table_spots(sim, centre, len(sel))):
        sim.place_ball(i, p, WORLD_ANCHOR)
    return sel


# --- both modes ------------------------------------------------------------------------------------
def fall_back(sim: Sim, balls: list[int], k: int) -> None:
    """Balls of the spoon fall back into bowl ``k`` (an injected short or empty scoop): in fast
    mode onto free places of its pile, in full mode just above its pile, where physics drops them."""
    if not balls:
        return
    if sim.fast:
        for i, p in zip(balls, free_slots(sim, k, len(balls))):
            sim.place_ball(i, p, k)
        return
    cfg = sim.cfg
    c = sim.d.xpos[sim.h.bowls[k].body]
    d = 2 * cfg.ball_radius + 0.002
    z = c[2] + cfg.bowl.height + cfg.ball_radius + 0.004
    for n, i in enumerate(balls):
        ring, j = divmod(n, 6)
        a = j * math.pi / 3 + ring * 0.5
        rad = d * (ring % 2 + 0.5) if n else 0.0
        sim.place_ball(i, (c[0] + rad * math.cos(a), c[1] + rad * math.sin(a), z + d * (ring // 2)), WORLD_ANCHOR)


def miss(sim: Sim, balls: list[int], k: int) -> None:
    """Balls of the spoon land on the table in front of bowl ``k`` (an injected partly missed drop)."""
    if not balls:
        return
    c = sim.d.xpos[sim.h.bowls[k].body]
    n = math.hypot(c[0], c[1]) or 1.0
    front = (c[0] - c[0] / n * 0.12, c[1] - c[1] / n * 0.12)
    for i, p in zip(balls, table_spots(sim, front, len(balls))):
        sim.place_ball(i, p + np.array([0, 0, 0.0 if sim.fast else 0.004]), WORLD_ANCHOR)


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
        sim.place_ball(int(i), p + np.array([0, 0, 0.0 if sim.fast else 0.004]), WORLD_ANCHOR)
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
