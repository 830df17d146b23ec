"""The world's watcher, run after every control sample of a path (and while the arm holds still):
strikes, falling bowls, the lift, the balls that must stay awake in ``full`` mode, the tofu piece
and the video."""

from __future__ import annotations

from typing import Callable

from quarc.sim.food import TofuPiece
from quarc.sim.physics import Sim
from quarc.robot.collisions import Collisions
from quarc.robot.events import Events
from quarc.robot.memory import StateView

TRAY_REACH = 0.06  # m: full mode keeps the balls this close to the tray centre awake (the tray's corners are 4.5 cm out)


class Ticker:
    def __init__(self, sim: Sim, view: StateView, collisions: Collisions, events: Events, tofu: TofuPiece):
        self.sim, self.view, self.collisions, self.events, self.tofu = sim, view, collisions, events, tofu
        self.h = sim.scene.handles
        self.frame: Callable[[], None] | None = None  # called every tick while a video records

    def __call__(self) -> str | None:
        sim, h, memory = self.sim, self.h, self.view.memory
        out = self.collisions.check()
        self.collisions.topple()
        self.events.raise_lift()
        if memory.carried and len(memory.carried_balls):
            sim.wake_balls(memory.carried_balls)
        if sim.welded(h.weld_spoon_hand):  # acts in full mode only
            sim.wake_balls_near(sim.d.site_xpos[h.spoon_tray_site], TRAY_REACH)
        self.tofu.update()
        if self.frame is not None:
            self.frame()
        return out
