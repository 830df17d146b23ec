"""The symbolic world: the QuARC scene as a state machine, no physics, no rendering."""

from __future__ import annotations

from quarc.tasks.model import Task
from quarc.world.dynamics import Outcome, apply
from quarc.world.layout import DEFAULT_LAYOUT, Layout
from quarc.world.preconditions import Affordance, check
from quarc.world.state import WorldState, initial_state


class SymbolicWorld:
    """Implements :class:`quarc.world.interface.World` with :func:`quarc.world.dynamics.apply`."""

    name = "symbolic"

    def __init__(self, task: Task, layout: Layout = DEFAULT_LAYOUT):
        self.task = task
        self.layout = layout
        self._state = initial_state(task)

    def reset(self) -> WorldState:
        self._state = initial_state(self.task)
        return self._state

    @property
    def state(self) -> WorldState:
        return self._state

    def check(self, skill: str) -> Affordance:
        return check(self._state, skill, self.layout)

    def execute(self, skill: str) -> Outcome:
        self._state, outcome = apply(self._state, skill, self.layout)
        return outcome

    def render(self, width=None, height=None):
        return None

    def close(self) -> None:
        pass


def make_world(kind: str, task: Task, **options):
    """Create a world by name: ``symbolic`` here; ``mujoco`` once the simulation is installed."""
    if kind == "symbolic":
        return SymbolicWorld(task, **options)
    if kind == "mujoco":
        try:
            from quarc.robot.world import MujocoWorld  # noqa: F401  (provided by the simulation package)
        except ImportError as e:
            from quarc.errors import QuarcError

            raise QuarcError(f"the MuJoCo world is not available: {e}") from e
        return MujocoWorld(task, **options)
    from quarc.errors import UnknownNameError

    raise UnknownNameError("world", kind, ["symbolic", "mujoco"])
