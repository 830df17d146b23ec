"""The world interface every backend implements: the symbolic model here, MuJoCo in ``quarc.robot``.

The judge, the planners and the CLI only see this interface and :class:`WorldState` snapshots.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

from quarc.tasks.model import Task
from quarc.world.dynamics import Outcome
from quarc.world.layout import Layout
from quarc.world.preconditions import Affordance
from quarc.world.state import WorldState


@runtime_checkable
class World(Protocol):
    task: Task
    layout: Layout

    def reset(self) -> WorldState:
        """Put the scene in the task's initial configuration and return its state."""

    @property
    def state(self) -> WorldState:
        """The current state snapshot."""

    def check(self, skill: str) -> Affordance:
        """Preconditions of ``skill`` in the current state."""

    def execute(self, skill: str) -> Outcome:
        """Run ``skill`` (even if infeasible) and return what happened."""

    def render(self, width: int | None = None, height: int | None = None):
        """An RGB image (H x W x 3 uint8 array) of the scene, or None when the world has no renderer."""

    def close(self) -> None:
        """Release simulator and renderer resources."""
