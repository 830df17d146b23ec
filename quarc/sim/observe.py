"""Reading the world state off the simulation.

Everything the judge and the predicates use comes from the physics, by geometry:

- a ball is *in* a bowl when it lies inside the bowl's flared wall in the bowl's own frame (up to
  2 cm above the rim), *on the spoon* when it lies inside the tray, *loose* otherwise;
- a bowl is *knocked over* when its axis is tilted more than 45 degrees; it is *in the
  dumbwaiter* when it stands inside the shaft;
- the spoon is in the hand when the hand's weld holds it; the door is open when its hinge is
  turned more than 0.1 rad; the lift has started when it has risen more than 2 cm.

What physics cannot say is kept in a :class:`Ledger`, filled as skills execute: where each ball
was last seen in a bowl (the source of a spoonful), why a ball or a bowl ended on the table
(the cause of a spill), the transfers of food by drops, the door operations and starts.

A spill is for good, as in the symbolic world: a ball that lies on the table clear of every bowl
when a skill ends (:func:`settle_spills`) stays spilled, even if a bowl later slides over it
(pulling a bowl across the food its far scoop flicked onto the table does not put the food back).
A ball that is loose only while a skill runs (in flight during a pour) is not spilled when it
lands in a bowl.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field

import numpy as np

from quarc.sim.physics import Sim
from quarc.tasks.model import TOFU
from quarc.world.state import HAND, HOLDER, BowlState, Load, Spill, Transfer, WorldState

LOOSE = -1
SPOON = -2
KNOCK_TILT = math.radians(45)
DOOR_OPEN = 0.1  # rad
LIFT_UP = 0.02  # m


@dataclass
class Ledger:
    """The history the simulation state does not hold."""

    last_bowl: list[str]  # per ball: the bowl it was last seen in
    transfers: list[Transfer] = field(default_factory=list)
    door_ops: list[str] = field(default_factory=list)
    starts: int = 0
    knocks: dict[str, tuple[int, str, str]] = field(default_factory=dict)  # colour -> (order, what, cause)
    loose: dict[int, tuple[int, str, str, int]] = field(default_factory=dict)  # ball -> (order, where, cause, event)
    context: tuple[str, str, int] = ("on the table", "it fell off", 0)  # (where, cause, event) for balls lost now
    order: int = 0
    tofu_load: str | None = None  # source bowl of a piece of tofu pudding on the spoon
    tofu_spills: list[tuple[int, str, str]] = field(default_factory=list)
    settled: set[int] = field(default_factory=set)  # balls spilled for good (see settle_spills)

    def next(self) -> int:
        self.order += 1
        return self.order


def containers(sim: Sim, knocked: set[int]) -> np.ndarray:
    """Per ball: the index of the bowl it is in, ``SPOON`` or ``LOOSE``."""
    cfg, h = sim.cfg, sim.h
    P = sim.ball_positions()
    out = np.full(len(P), LOOSE, dtype=np.int32)
    if not len(P):
        return out
    bg = cfg.bowl
    if sim.welded(h.weld_spoon_hand):
        tp, R = sim.tray_frame()
        L = (P - tp) @ R
        sp = cfg.spoon
        on = ((np.abs(L[:, 0]) <= sp.tray_length / 2 + 0.008) & (np.abs(L[:, 1]) <= sp.tray_width / 2 + 0.003)
              & (L[:, 2] >= -0.004) & (L[:, 2] <= sp.tray_wall + 0.02))
        out[on] = SPOON
    top = bg.height + bg.wall_lift
    for k, b in enumerate(h.bowls):
        pos = sim.d.xpos[b.body]
        R = sim.d.xmat[b.body].reshape(3, 3)
        L = (P - pos) @ R
        z = L[:, 2]
        r = np.hypot(L[:, 0], L[:, 1])
        lim = bg.floor_radius + bg.flare * np.clip(z - bg.base, 0.0, top - bg.base) + 0.002
        inside = (out == LOOSE) & (z >= -0.004) & (z <= top + 0.02) & (r <= lim)
        out[inside] = k
    return out


def settle_spills(sim: Sim, ledger: Ledger, where: np.ndarray) -> None:
    """At the end of a skill: every loose ball that lies on the table (not on a rim, a spoon or
    a knocked bowl) clear of every bowl's rim is spilled for good."""
    loose = [i for i in np.flatnonzero(where == LOOSE) if int(i) not in ledger.settled]
    if not loose:
        return
    cfg = sim.cfg
    P = sim.ball_positions()[loose]
    r = cfg.ball_radius
    on_table = P[:, 2] < cfg.table_top + 2.5 * r
    centres = np.array([sim.d.xpos[b.body][:2] for b in sim.h.bowls])
    if len(centres):
        d = np.linalg.norm(P[:, None, :2] - centres[None, :, :], axis=2).min(axis=1)
        clear = d > cfg.bowl.rim_radius + r
    else:
        clear = np.ones(len(loose), dtype=bool)
    ledger.settled.update(int(i) for i, ok in zip(loose, on_table & clear) if ok)


def _food_words(contents) -> str:
    return ", ".join(t for t, _ in contents)


def read_state(sim: Sim, ledger: Ledger, hand_at: str | None, tofu=None) -> tuple[WorldState, np.ndarray]:
    """The :class:`WorldState` of the simulation now (and the ball containers); updates the
    ledger's memory of where balls were last seen and of newly loose balls."""
    cfg, h, info = sim.cfg, sim.h, sim.scene.balls
    knocked = {k for k in range(len(h.bowls)) if sim.bowl_tilt(k) > KNOCK_TILT}
    where = containers(sim, knocked)
    if ledger.settled:  # spilled for good: on the table, whatever lies over them now
        where[sorted(ledger.settled)] = LOOSE
    for i, c in enumerate(where):
        if c >= 0 and c not in knocked:
            ledger.last_bowl[i] = h.bowls[c].color
        elif c == LOOSE or c in knocked:
            if i not in ledger.loose:
                ledger.loose[i] = (ledger.next(), *ledger.context)
        if c >= 0 and c not in knocked and i in ledger.loose:
            del ledger.loose[i]  # it landed in a bowl after all
    bowls = []
    in_dw = None
    (cx0, cx1), (cy0, cy1) = cfg.cabinet_x, cfg.cabinet_y
    for k, b in enumerate(h.bowls):
        x, y, z = sim.d.xpos[b.body]
        inside = cx0 < x < cx1 and cy0 + 0.01 < y < cy1 and z > cfg.table_top - 0.05
        if inside and k not in knocked:
            in_dw = b.color
        if k in knocked:
            contents = ()
        else:
            c = Counter(info.topping[i] for i in np.flatnonzero(where == k))
            contents = tuple(sorted(c.items()))
        bowls.append(BowlState(color=b.color, x=float(x), y=float(y), tofu=b.tofu, contents=contents,
                               knocked=k in knocked, in_dumbwaiter=inside and k not in knocked))
    spoon = HAND if sim.welded(h.weld_spoon_hand) else HOLDER
    load = None
    on = np.flatnonzero(where == SPOON)
    if spoon == HAND and on.size:
        src = Counter(ledger.last_bowl[i] for i in on).most_common(1)[0][0]
        top = Counter(info.topping[i] for i in on).most_common(1)[0][0]
        load = Load(src, top, int(on.size))
    if spoon == HAND and tofu is not None and tofu.on_spoon():
        load = Load(tofu.source, TOFU, 1)
    # spills: knocked bowls, then loose balls grouped by cause
    spills: list[tuple[int, Spill]] = []
    for k in sorted(knocked):
        c = h.bowls[k].color
        order, what, cause = ledger.knocks.get(c, (ledger.next(), f"the {c} bowl", "it was knocked over"))
        ledger.knocks.setdefault(c, (order, what, cause))
        spills.append((order, Spill(what, "knocked over onto the table", cause)))
    knocked_colors = {h.bowls[k].color for k in knocked}
    groups: dict[tuple[str, str, str], list[int]] = {}
    for i, (order, where_s, cause, event) in ledger.loose.items():
        if cause.startswith("knock:") and cause[6:] in knocked_colors:
            continue
        groups.setdefault((event, where_s, cause, info.topping[i]), []).append(order)
    for (_, where_s, cause, top), orders in groups.items():
        spills.append((min(orders), Spill(f"{len(orders)} balls of {top}", where_s, cause)))
    for order, where_s, cause, _ in ledger.tofu_spills:
        spills.append((order, Spill(TOFU, where_s, cause)))
    spills.sort(key=lambda s: s[0])
    state = WorldState(
        bowls=tuple(bowls), spoon=spoon, load=load, hand_at=hand_at,
        door_open=sim.door_angle() > DOOR_OPEN, lift_started=sim.lift_height() > LIFT_UP, dumbwaiter=in_dw,
        transfers=tuple(ledger.transfers), spills=tuple(s for _, s in spills), door_ops=tuple(ledger.door_ops),
        starts=ledger.starts,
    )
    return state, where
