"""Worlds by name (:data:`WORLDS`, entry-point group ``quarc.worlds``): ``symbolic`` here, and
``mujoco``, which the simulation registers by its entry point (``quarc.robot.world:MujocoWorld``
in ``pyproject.toml``), so that this layer never imports the simulator.

A world class is called as ``World(task, **options)`` and implements
:class:`quarc.world.interface.World`; its ``run_settings`` attribute names the run settings it
takes (``("physics",)`` for MuJoCo).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from quarc.registry import Registry
from quarc.tasks.model import Task

WORLDS = Registry("world", group="quarc.worlds")
WORLDS.register("symbolic", "quarc.world.symbolic:SymbolicWorld",
                description="the QuARC scene as a state machine: no physics, no rendering")


def make_world(kind: str, task: Task, **options):
    """The world ``kind`` for ``task``; ``options`` go to its class."""
    return WORLDS.create(kind, task, **options)


def create_for_run(kind: str, task: Task, settings: Mapping[str, Any], **options):
    """The world ``kind`` for ``task`` with those of the run ``settings`` it declares (``physics``,
    ...) and ``options``."""
    return WORLDS.create_for_run(kind, settings, task, **options)
