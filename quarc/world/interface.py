"""The world interface every backend implements: the symbolic model here, MuJoCo in ``quarc.robot``.

The judge, the planners and the CLI only see this interface and :class:`WorldState` snapshots.
A world class declares what it can do as class attributes (:data:`CAPABILITIES`); the run, the
gym env and the CLI decide by them, never by the world's name, so a plugin world that declares
``takes_faults = True`` gets ``--faults``, one that declares ``renders = True`` observation
images, and so on. :data:`quarc.world.worlds.WORLDS` refuses a world class that leaves one out.
A class that subclasses :class:`World` (the built-in worlds do) inherits the default of
:meth:`World.faults_taken`.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, Protocol, runtime_checkable

from quarc.tasks.model import Task
from quarc.world.dynamics import Outcome
from quarc.world.faults import FAULTS
from quarc.world.layout import Layout
from quarc.world.preconditions import Affordance
from quarc.world.state import WorldState


@runtime_checkable
class World(Protocol):
    task: Task
    layout: Layout
    #: executes the fault courses of ``--faults`` (:func:`quarc.world.faults.install` gives it
    #: ``faults``); which of them, in which of its modes, :meth:`faults_taken` says
    takes_faults: bool
    #: :meth:`render` returns images: observation images for the planners, the gym env's ``image``
    renders: bool
    #: ``record_video(path, fps, size)`` and ``stop_video()`` write the episode's video (``--video``)
    records_video: bool
    #: the run settings it takes as keyword arguments (``("physics",)`` for MuJoCo;
    #: :func:`quarc.world.worlds.create_for_run`)
    run_settings: tuple[str, ...]
    #: optional (a class without it is taken as False): ``save_state()`` returns what the world
    #: needs to go on exactly from its present state, and ``restore_state(saved)`` puts a world
    #: made for the same scene (:meth:`scene_of`) and settings in it, so that a pool of worlds
    #: serves many episodes (:mod:`quarc.eval.pool`); such a world's :meth:`check` leaves it as it is
    saves_state: bool
    #: optional: MB of memory a world of its own costs an episode in flight; with
    #: ``$QUARC_WORLDS`` unset, a run whose worlds would take over half the machine's memory shares
    #: a pool of them (:func:`quarc.eval.pool.pool_size`). 0: never pooled by that rule
    world_mb: float = 0.0
    #: optional: a pool of its worlds in a run of one process keeps each in a simulator process
    #: of its own (``$QUARC_POOL=auto``, :func:`quarc.eval.pool.worlds_in_processes`), so that its
    #: skills' Python runs beside the episodes' instead of under one GIL. False: in the pool's threads
    pool_processes: bool = False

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

    @classmethod
    def faults_taken(cls, settings: Mapping[str, Any]) -> tuple[str, ...]:
        """The faults (:data:`quarc.world.faults.FAULTS`) its episodes execute with the run
        ``settings`` (e.g. ``{"physics": "full"}``): by default every one when it
        ``takes_faults``, none otherwise. A world that executes only some, or only in some of its
        modes, says so here; ``--faults`` then refuses the others before the run."""
        return tuple(FAULTS) if cls.takes_faults else ()

    @classmethod
    def scene_of(cls, task: Task):
        """What of ``task`` a world of this class is built from: two tasks with equal scenes (and
        the same run settings) get worlds that differ in nothing, so that a pool's world of one
        serves an episode of the other after :meth:`restore_state`. By default the whole task; a
        world built from the task's bowls alone (its paraphrases, other seeds and fault draws share
        it) says so."""
        return task


#: The capabilities every world class declares (class attributes of :class:`World`).
CAPABILITIES = ("takes_faults", "renders", "records_video", "run_settings", "faults_taken")


def undeclared(world_class) -> list[str]:
    """The capabilities of :data:`CAPABILITIES` that ``world_class`` does not declare."""
    return [c for c in CAPABILITIES if not hasattr(world_class, c)]
