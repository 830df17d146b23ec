"""Bowls the arm runs into: which contacts count as a strike, knocking a struck bowl over (a
scripted topple), and the topple itself, tick by tick.

While a path runs with a :class:`~quarc.skills.context.Strike`, every contact of a bowl with the
door, the held spoon or a carried bowl strikes it (the bowl the skill works on is exempt):
``KNOCK`` knocks it over and the path goes on; ``KNOCK_CARRIED`` knocks the carried bowl over
when the door meets it and stops the path.
"""

from __future__ import annotations

import math

import numpy as np

from quarc.sim._mj import mujoco as _mujoco
from quarc.sim.food import TofuPiece
from quarc.sim.handles import BALL_OWNER, DOOR_OWNER, SPOON_OWNER
from quarc.sim.physics import Sim
from quarc.sim.pieces import BALL
from quarc.skills.context import Policy, Strike
from quarc.robot.memory import StateView
from quarc.tasks.model import TOFU

mujoco = _mujoco()

TOPPLE_TIME = 0.4  # s for a struck bowl to fall over
TOPPLE_ANGLE = math.radians(100)
ABORT = "abort"  # what a tick returns to stop the path


class Collisions:
    def __init__(self, sim: Sim, view: StateView, tofu: TofuPiece):
        self.sim, self.view, self.tofu = sim, view, tofu
        self.h = sim.scene.handles
        self.cfg = sim.cfg
        self.reset()

    def reset(self) -> None:
        self.strike: Strike | None = None  # while a path runs
        self.sim.watch = False
        self.exempt: set[int] = set()
        self.struck: list[int] = []  # bowls the path ran into, in order
        self.toppling: dict[int, tuple] = {}  # bowl -> (t0, pivot, axis, p0, q0)

    def arm(self, strike: Strike | None, exempt: int | None) -> None:
        self.strike, self.struck = strike, []
        self.sim.watch = strike is not None  # the contacts of every physics step, for check()
        self.exempt = {exempt} if exempt is not None else set()

    def disarm(self) -> None:
        self.strike = None
        self.sim.watch = False

    def struck_colors(self) -> tuple[str, ...]:
        return tuple(dict.fromkeys(self.h.bowls[k].color for k in self.struck))

    def falling_until(self) -> float | None:
        """When the last bowl still falling will lie on its side (sim time), if one is falling."""
        if not self.toppling:
            return None
        return max(t0 for t0, *_ in self.toppling.values()) + TOPPLE_TIME

    # -- knocking a bowl over -----------------------------------------------------------------------
    def knock(self, k: int, cause: str, away=None) -> None:
        """Bowl ``k`` is hit: it falls over (scripted: a weld turns it onto its side in
        ``TOPPLE_TIME``), its food is spilled."""
        memory = self.view.memory
        if k in memory.knocked:
            return
        sim, h = self.sim, self.h
        b = h.bowls[k]
        where = self.view.containers()
        bs = self.view.state.bowl(b.color)
        what = f"the {b.color} bowl"
        if bs is not None and bs.has_food:
            what += f" and its {TOFU if bs.tofu else ', '.join(t for t, _ in bs.contents)}"
        ledger = memory.ledger
        ledger.knocks[b.color] = (ledger.next(), what, cause)
        for i in np.flatnonzero(where == k):
            ledger.loose[int(i)] = (ledger.order, "", f"knock:{b.color}", -1)
        if sim.welded(b.weld):
            sim.release(b.weld)
        memory.carried.discard(k)
        c = sim.d.xpos[b.body].copy()
        if away is None:
            n = math.hypot(c[0], c[1]) or 1.0
            away = (c[0] / n, c[1] / n)
        a = np.array([away[0], away[1], 0.0])
        a /= np.linalg.norm(a) or 1.0
        pivot = c + a * (self.cfg.bowl.rim_radius - 0.004)
        axis = np.cross([0.0, 0.0, 1.0], a)
        p0, q0 = sim.body_pose(b.body)
        self.toppling[k] = (sim.sim_time, pivot, axis, p0, q0)
        sim.weld_to_world(b.fixed, b.body)
        # a fallen bowl is part of the spill: food still meets it, nothing else does
        g = list(b.geoms)
        sim.m.geom_contype[g] = 0
        sim.m.geom_conaffinity[g] = BALL
        memory.knocked.add(k)
        sim.balls.spill_bowl(k, a)
        if memory.hand_at == b.color:
            memory.hand_at = None
        if self.tofu.anchor == k:
            self.tofu.to_table(c[:2] + a[:2] * 0.15)

    # -- per control tick ---------------------------------------------------------------------------
    def check(self) -> str | None:
        """Strike whatever the door, the held spoon or a carried bowl touches now; ``ABORT`` when
        the path must stop."""
        if self.strike is None:
            return None
        policy, cause = self.strike.policy, self.strike.cause
        h, memory = self.h, self.view.memory
        owner = h.geom_owner
        con = self.sim.contacts()
        if not len(con):
            return None
        o = owner[con]
        # only a bowl touched by something that is neither a ball nor unowned can be struck (the
        # loop below skips every other pair): drop the rest first, most of them balls
        keep = ((o >= 0) & (o < 100)).any(axis=1) & ((o >= 0) & (o != BALL_OWNER)).all(axis=1)
        if not keep.all():
            con, o = con[keep], o[keep]
        spoon_in_hand = self.sim.welded(h.weld_spoon_hand)
        for (a, b), (ga, gb) in zip(o, con):
            for hit, by, g in ((a, b, ga), (b, a, gb)):
                if hit < 0 or hit >= 100 or hit in memory.knocked or hit in self.exempt:
                    continue
                striker = (by == DOOR_OWNER or (by == SPOON_OWNER and spoon_in_hand)
                           or (0 <= by < 100 and by in memory.carried))
                if not striker or hit in memory.carried:
                    continue
                if policy is Policy.KNOCK_CARRIED and by == DOOR_OWNER:
                    continue
                c = self.sim.d.xpos[h.bowls[hit].body]
                p = self.sim.d.geom_xpos[gb if g == ga else ga]
                away = (c[0] - p[0], c[1] - p[1])
                self.knock(int(hit), cause, away)
                self.struck.append(int(hit))
            if policy is Policy.KNOCK_CARRIED:
                for car, by in ((a, b), (b, a)):
                    if 0 <= car < 100 and car in memory.carried and by == DOOR_OWNER:
                        self.knock(int(car), cause, (0.0, -1.0))
                        self.struck.append(int(car))
                        return ABORT
        return None

    def topple(self) -> None:
        """Turn every falling bowl a step further onto its side."""
        sim = self.sim
        for k, (t0, pivot, axis, p0, q0) in list(self.toppling.items()):
            f = min(1.0, (sim.sim_time - t0) / TOPPLE_TIME)
            ang = TOPPLE_ANGLE * (f * f * (3 - 2 * f))
            rq = np.zeros(4)
            mujoco.mju_axisAngle2Quat(rq, axis, ang)
            pos = np.zeros(3)
            mujoco.mju_rotVecQuat(pos, p0 - pivot, rq)
            q = np.zeros(4)
            mujoco.mju_mulQuat(q, rq, q0)
            b = self.h.bowls[k]
            sim.weld_to_world(b.fixed, b.body, pos + pivot + np.array([0, 0, 0.004 * math.sin(ang)]), q)
            if f >= 1.0:
                del self.toppling[k]
