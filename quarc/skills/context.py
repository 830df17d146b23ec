"""The contract between the skills and the simulator: what a skill module may use while it runs.

A skill's ``run(ctx, sit, course)`` sees only a :class:`SkillContext`: the current state, the
scene configuration, the arm following a path (with what happens to a bowl it runs into, a
:class:`Strike`), and the bookkeeping of food that the physics cannot do alone (where lost food
is, what a drop delivered). :class:`quarc.robot.toolkit.Toolkit` implements it on MuJoCo.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum
from typing import Protocol, runtime_checkable

from quarc.sim.config import SceneConfig
from quarc.skills.path import SkillPath
from quarc.world.state import WorldState


class Policy(Enum):
    """What happens to a bowl that the spoon, the door or a carried bowl runs into."""

    KNOCK = "knock"  # it is knocked over; the path goes on
    KNOCK_CARRIED = "knock-carried"  # the carried bowl runs into the door: it is knocked over and the path stops


@dataclass(frozen=True)
class Strike:
    policy: Policy
    cause: str  # why, in the spill the knocked bowl becomes


def knock(cause: str) -> Strike:
    return Strike(Policy.KNOCK, cause)


def knock_carried(cause: str) -> Strike:
    return Strike(Policy.KNOCK_CARRIED, cause)


@runtime_checkable
class SkillContext(Protocol):
    cfg: SceneConfig

    @property
    def state(self) -> WorldState:
        """The state now (read off the simulation when something changed)."""

    def bowl_xy(self, color: str) -> tuple[float, float]:
        """Where the ``color`` bowl stands now."""

    def follow(self, path: SkillPath, target: str | None = None, strike: Strike | None = None) -> None:
        """The arm tracks ``path``; ``target``: the bowl the skill works on (the spoon may touch
        it); ``strike``: what happens to any other bowl it runs into."""

    def struck(self) -> tuple[str, ...]:
        """The bowls the last :meth:`follow` ran into, in order."""

    def lose_food(self, where: str, cause: str) -> None:
        """Food that ends outside the bowls from now on lies ``where``, because ``cause``."""

    def spoon_load(self) -> dict[int, str]:
        """The balls on the spoon now, each with the bowl it was scooped from."""

    def tofu_on_spoon(self) -> str | None:
        """The bowl a piece of tofu pudding on the spoon comes from, if there is one."""

    def record_transfers(self, before: dict[int, str], tofu_source: str | None) -> list[str]:
        """Transfers of the food that was on the spoon (``before``) into the bowls it lies in
        now; returns those bowls' colours."""

    def tray_position(self) -> tuple[float, float, float]:
        """Where the spoon's tray is."""

    def place_hand(self, color: str | None) -> None:
        """The hand is now at the ``color`` bowl (None: at no bowl)."""

    def fall_back(self, color: str, n: int | None = None) -> int:
        """An injected fault: ``n`` balls (None: all, tofu pudding too) of the spoon fall back into
        the ``color`` bowl; returns how many did."""

    def unstruck(self) -> None:
        """The injected fault of this execution found nothing to act on (a short scoop of a
        spoonful of one ball): the execution went as intended, and the fault did not strike."""

    def miss(self, color: str, n: int) -> int:
        """An injected fault: ``n`` balls of the spoon land on the table in front of the ``color``
        bowl (where and why: set by :meth:`lose_food` first); returns how many did."""
