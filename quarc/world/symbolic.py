"""The symbolic world: the QuARC scene as a state machine, no physics, no rendering."""

from __future__ import annotations

from quarc.tasks.model import Task
from quarc.world.dynamics import Outcome, apply
from quarc.world.interface import World
from quarc.world.layout import DEFAULT_LAYOUT, Layout
from quarc.world.preconditions import Affordance, check
from quarc.world.state import WorldState, initial_state


class SymbolicWorld(World):
    """Implements :class:`quarc.world.interface.World` with :func:`quarc.world.dynamics.apply`."""

    name = "symbolic"
    takes_faults = True  # executes the fault courses of --faults (quarc.world.faults.install)
    renders = False  # no images: render() returns None
    records_video = False
    run_settings: tuple[str, ...] = ()  # takes none of a run's settings
    saves_state = True  # save_state() / restore_state() (quarc.eval.pool)

    def __init__(self, task: Task, layout: Layout = DEFAULT_LAYOUT):
        self.task = task
        self.layout = layout
        self._state = initial_state(task)
        self.faults = None  # the episode's FaultPlan (quarc.world.faults.install), if any

    def reset(self) -> WorldState:
        self._state = initial_state(self.task)
        return self._state

    @property
    def state(self) -> WorldState:
        return self._state

    def check(self, skill: str) -> Affordance:
        return check(self._state, skill, self.layout)

    def execute(self, skill: str) -> Outcome:
        self._state, outcome = apply(self._state, skill, self.layout, faults=self.faults)
        return outcome

    @classmethod
    def scene_of(cls, task: Task):
        return task.bowls  # its initial state is the bowls' (quarc.world.state.initial_state)

    def save_state(self) -> WorldState:
        return self._state  # a frozen snapshot

    def restore_state(self, saved: WorldState) -> None:
        self._state = saved

    def render(self, width=None, height=None):
        return None

    def close(self) -> None:
        pass
