"""Worlds by name (:data:`WORLDS`, entry-point group ``quarc.worlds``): ``symbolic`` here, and
``mujoco``, which the simulation registers by its entry point (``quarc.robot.world:MujocoWorld``
in ``pyproject.toml``), so that this layer never imports the simulator.

A world class is called as ``World(task, **options)`` and implements
:class:`quarc.world.interface.World`, capabilities included: ``takes_faults``, ``renders``,
``records_video`` and ``run_settings`` (the run settings it takes, ``("physics",)`` for MuJoCo).
A class that does not declare them all is refused when it is loaded.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from quarc.errors import QuarcError
from quarc.registry import Registry
from quarc.tasks.model import Task
from quarc.world.interface import CAPABILITIES, undeclared


def _check_class(name: str, world_class) -> str | None:
    left = undeclared(world_class)
    if left:
        return (f"does not declare {', '.join(left)} (every world class declares {', '.join(CAPABILITIES)}: "
                "quarc.world.interface.World)")
    return None


WORLDS = Registry("world", group="quarc.worlds", check=_check_class)
WORLDS.register("symbolic", "quarc.world.symbolic:SymbolicWorld",
                description="the QuARC scene as a state machine: no physics, no rendering")


def make_world(kind: str, task: Task, **options):
    """The world ``kind`` for ``task``; ``options`` go to its class."""
    return WORLDS.create(kind, task, **options)


def create_for_run(kind: str, task: Task, settings: Mapping[str, Any], **options):
    """The world ``kind`` for ``task`` with those of the run ``settings`` it declares (``physics``,
    ...) and ``options``."""
    return WORLDS.create_for_run(kind, settings, task, **options)


def takes_setting(kind: str, setting: str) -> bool:
    """Whether the world ``kind`` takes the run setting ``setting`` (``physics``, ...)."""
    return setting in WORLDS.load(kind).run_settings


def world_label(kind: str, physics: str | None) -> str:
    """The world of a run as shown: ``"mujoco (fast)"`` when its class takes the physics setting,
    ``"symbolic"`` else; a world this installation cannot load (a run made elsewhere) is named alone."""
    try:
        takes = takes_setting(kind, "physics")
    except QuarcError:
        takes = False
    return f"{kind} ({physics})" if takes and physics else kind
