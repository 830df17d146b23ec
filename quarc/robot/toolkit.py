"""The :class:`~quarc.skills.context.SkillContext` the skill modules run on, on MuJoCo: the arm
following paths (with strikes armed, events handled and the world watched at every tick), and
the bookkeeping of food that the physics cannot do alone."""

from __future__ import annotations

import math

import numpy as np

from quarc.sim.config import SceneConfig
from quarc.sim import food as F
from quarc.sim.food import TofuPiece
from quarc.sim.observe import SPOON
from quarc.sim.physics import Sim
from quarc.skills.common import SAFE_HEIGHT, hand_wp
from quarc.skills.context import Strike
from quarc.skills.path import SkillPath
from quarc.robot.collisions import Collisions
from quarc.robot.events import Events
from quarc.robot.executor import Executor
from quarc.robot.memory import StateView
from quarc.robot.ticks import Ticker
from quarc.tasks.model import TOFU
from quarc.world.specs.base import Tally
from quarc.world.state import Transfer, WorldState

CAREFUL = 2.0  # transits take this much longer while the spoon carries food


class Toolkit:
    """Implements :class:`quarc.skills.context.SkillContext`."""

    def __init__(self, sim: Sim, executor: Executor, view: StateView, collisions: Collisions,
                 events: Events, ticker: Ticker, tofu: TofuPiece):
        self.sim, self.executor, self.view = sim, executor, view
        self.collisions, self.events, self.tick, self.tofu = collisions, events, ticker, tofu
        self.cfg: SceneConfig = sim.cfg
        self.h = sim.scene.handles
        self.fault_unstruck = False  # set by unstruck() during an execution; the world withdraws the fault

    @property
    def state(self) -> WorldState:
        return self.view.state

    def bowl_xy(self, color: str) -> tuple[float, float]:
        b = self.state.bowl(color)
        return (b.x, b.y)

    def _bowl_index(self, color: str) -> int:
        for k, b in enumerate(self.h.bowls):
            if b.color == color:
                return k
        raise KeyError(color)

    # -- the arm ------------------------------------------------------------------------------------
    def follow(self, path: SkillPath, target: str | None = None, strike: Strike | None = None) -> None:
        memory = self.view.memory
        memory.target = self._bowl_index(target) if target else None
        self.collisions.arm(strike, memory.target)
        food = self.state.load is not None and self.sim.mode.careful_with_food
        slow = CAREFUL if food else 1.0
        try:
            run = self.executor.run(path, on_event=self.events, tick=self.tick, slow=slow, smooth=food)
            if run.aborted:  # the arm backs off upwards
                self._retreat()
            until = self.collisions.falling_until()
            if until is not None:  # let whatever was hit finish falling
                self.executor.hold(max(0.0, until - self.sim.sim_time) + 0.02, tick=self.tick)
        finally:
            self.collisions.disarm()
            self.view.invalidate()

    def _retreat(self) -> None:
        p, _ = self.sim.hand_pose()
        m = self.sim.d.site_xmat[self.h.ee_site]
        up = hand_wp((float(p[0]), float(p[1]), self.cfg.table_top + SAFE_HEIGHT), math.atan2(m[3], m[0]), 0.6)
        self.executor.run(SkillPath("retreat", (up,)), tick=self.tick, transit=False)

    def struck(self) -> tuple[str, ...]:
        return self.collisions.struck_colors()

    def place_hand(self, color: str | None) -> None:
        self.view.memory.hand_at = color

    def tray_position(self) -> tuple[float, float, float]:
        p, _ = self.sim.tray_frame()
        return float(p[0]), float(p[1]), float(p[2])

    # -- food the physics cannot account for alone --------------------------------------------------
    def lose_food(self, where: str, cause: str) -> None:
        self.view.containers()  # attribute what is loose already to the previous context
        ledger = self.view.memory.ledger
        ledger.context = (where, cause, ledger.next())

    def spoon_load(self) -> dict[int, str]:
        where = self.view.containers()
        last = self.view.memory.ledger.last_bowl
        return {int(i): last[i] for i in np.flatnonzero(where == SPOON)}

    def tofu_on_spoon(self) -> str | None:
        return self.tofu.source if self.tofu.on_spoon() else None

    def record_transfers(self, before: dict[int, str], tofu_source: str | None) -> list[str]:
        where = self.view.containers()
        memory, info, bowls = self.view.memory, self.sim.scene.balls, self.h.bowls
        groups: dict[tuple[str, str, str], int] = {}
        for i, src in before.items():
            k = int(where[i])
            if k >= 0 and k not in memory.knocked:
                key = (src, bowls[k].color, info.topping[i])
                groups[key] = groups.get(key, 0) + 1
        for (src, tgt, top), n in groups.items():
            memory.ledger.transfers.append(Transfer(src, tgt, top, n))
        if tofu_source is not None and self.tofu.anchor is not None and self.tofu.anchor >= 0:
            tgt = bowls[self.tofu.anchor].color
            memory.ledger.transfers.append(Transfer(tofu_source, tgt, TOFU, 1))
            groups[(tofu_source, tgt, TOFU)] = 1
        self.view.invalidate()
        return sorted({k[1] for k in groups})

    # -- injected faults (quarc.world.faults) --------------------------------------------------------
    def fall_back(self, color: str, n: int | None = None) -> int:
        k = self._bowl_index(color)
        if n is None and self.tofu.on_spoon():
            self.tofu.to_bowl(k)
            self.view.invalidate()
            return 1
        on = sorted(self.spoon_load())
        balls = on if n is None else on[len(on) - min(n, len(on)):]
        self.sim.balls.fall_back(balls, k)
        self.view.invalidate()
        return len(balls)

    def unstruck(self) -> None:
        self.fault_unstruck = True

    def miss(self, color: str, n: int) -> int:
        on = sorted(self.spoon_load())
        balls = on[len(on) - min(n, len(on)):]
        F.miss(self.sim, balls, self._bowl_index(color))
        self.view.invalidate()
        return len(balls)

    # -- what the judge counts ----------------------------------------------------------------------
    def tally(self, tally: Tally) -> None:
        ledger = self.view.memory.ledger
        if tally is Tally.START:
            ledger.starts += 1
        else:
            ledger.door_ops.append(tally.value)
        self.view.invalidate()
