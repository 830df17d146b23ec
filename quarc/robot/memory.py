"""What an episode in the MuJoCo world remembers besides the physics, and the
:class:`~quarc.world.state.WorldState` read off both (cached until something changes)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from quarc.sim._mj import mujoco as _mujoco
from quarc.sim.food import TofuPiece
from quarc.sim.observe import Ledger, read_state, settle_spills
from quarc.sim.physics import Sim
from quarc.world.state import WorldState

mujoco = _mujoco()


@dataclass
class Memory:
    """Reset with the world. Bowls are by index into the scene's handles."""

    ledger: Ledger
    hand_at: str | None = None  # the bowl the hand is at (the skills say so)
    target: int | None = None  # the bowl the running path works on
    carried: set[int] = field(default_factory=set)  # bowls welded to the hand
    carried_balls: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))  # full mode: the balls in them
    knocked: set[int] = field(default_factory=set)  # bowls knocked over

    def note_carried_balls(self, where: np.ndarray) -> None:
        """Remember which balls (``where``: their containers now) lie in the carried bowls: the
        tick keeps them awake in ``full`` mode."""
        self.carried_balls = np.flatnonzero(np.isin(where, list(self.carried)))


class StateView:
    """The state of the simulation and the memory, read again only after :meth:`invalidate`."""

    def __init__(self, sim: Sim, tofu: TofuPiece):
        self.sim, self.tofu = sim, tofu
        self.memory: Memory | None = None
        self.reset(None)

    def reset(self, memory: Memory | None) -> None:
        self.memory = memory
        self._state: WorldState | None = None
        self._where: np.ndarray | None = None
        self._dirty = True

    def invalidate(self) -> None:
        self._dirty = True

    @property
    def state(self) -> WorldState:
        if self._dirty or self._state is None:
            mujoco.mj_kinematics(self.sim.m, self.sim.d)
            m = self.memory
            self._state, self._where = read_state(self.sim, m.ledger, m.hand_at, self.tofu)
            self._dirty = False
        return self._state

    def settle_spills(self) -> None:
        """At the end of a skill: what lies loose on the table now stays spilled, whatever slides
        over it later (:func:`quarc.sim.observe.settle_spills`)."""
        _ = self.state
        settle_spills(self.sim, self.memory.ledger, self._where)

    def containers(self) -> np.ndarray:
        """Per ball, where it is now (read afresh): a bowl index, ``SPOON`` or ``LOOSE``."""
        self._dirty = True
        _ = self.state
        return self._where
