"""The symbolic state of the QuARC scene: a frozen snapshot that predicates and the judge read.

The same :class:`WorldState` is produced by the symbolic model (:mod:`quarc.world.symbolic`) and,
read off the physics, by the MuJoCo simulation; everything downstream sees only this.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, replace

from quarc.tasks.model import TOFU, Task

HOLDER = "holder"
HAND = "hand"
#: The cause of food that an injected execution fault (``--faults``) put on the table starts with
#: this: it is recorded as the harness's doing, never as the planner's spill.
INJECTED = "injected fault"


@dataclass(frozen=True)
class BowlState:
    color: str
    x: float
    y: float
    tofu: bool
    contents: tuple[tuple[str, int], ...]  # (topping, balls), sorted by name; tofu bowls: ()
    knocked: bool = False  # knocked over; its contents were spilled
    in_dumbwaiter: bool = False

    @property
    def on_table(self) -> bool:
        return not self.in_dumbwaiter

    @property
    def balls(self) -> int:
        return sum(n for _, n in self.contents)

    @property
    def has_food(self) -> bool:
        return self.tofu or self.balls > 0

    @property
    def main_topping(self) -> str | None:
        if self.tofu:
            return TOFU
        if not self.contents:
            return None
        return max(self.contents, key=lambda c: (c[1], c[0]))[0]

    def amount_of(self, topping: str) -> int:
        return dict(self.contents).get(topping, 0)


@dataclass(frozen=True)
class Load:
    """Food on the spoon: where it came from, what it is, how many balls."""

    source: str
    topping: str
    balls: int


@dataclass(frozen=True)
class Transfer:
    """One drop of one spoonful from ``source`` into ``target``."""

    source: str
    target: str
    topping: str
    balls: int


@dataclass(frozen=True)
class Spill:
    """Food that ended outside every bowl, or a bowl knocked over."""

    what: str  # e.g. "12 balls of mung beans" or "the red bowl"
    where: str
    cause: str

    def __str__(self) -> str:
        return f"{self.what} {self.where} ({self.cause})"

    @property
    def injected(self) -> bool:
        """Put there by an injected fault, not by the planner."""
        return self.cause.startswith(INJECTED)


@dataclass(frozen=True)
class WorldState:
    bowls: tuple[BowlState, ...]
    spoon: str = HOLDER  # HOLDER | HAND
    load: Load | None = None
    hand_at: str | None = None  # the bowl the end effector is at, if any
    door_open: bool = False
    lift_started: bool = False
    dumbwaiter: str | None = None  # colour of the bowl inside the dumbwaiter
    transfers: tuple[Transfer, ...] = ()
    spills: tuple[Spill, ...] = ()
    door_ops: tuple[str, ...] = ()  # every open/close attempted, in order ("open", "close")
    starts: int = 0  # how many times start_dumbwaiter was executed

    # --- lookups -------------------------------------------------------------------------
    def bowl(self, color: str) -> BowlState | None:
        for b in self.bowls:
            if b.color == color:
                return b
        return None

    @property
    def table_bowls(self) -> tuple[BowlState, ...]:
        return tuple(b for b in self.bowls if b.on_table and not b.knocked)

    @property
    def planner_spills(self) -> tuple[Spill, ...]:
        """The spills the planner caused (those of injected faults left out)."""
        return tuple(sp for sp in self.spills if not sp.injected)

    @property
    def knocked(self) -> tuple[str, ...]:
        return tuple(b.color for b in self.bowls if b.knocked)

    def scoops(self) -> Counter:
        """Drops per (source, target, topping), ignoring spoonfuls returned to their own bowl."""
        return Counter((t.source, t.target, t.topping) for t in self.transfers if t.source != t.target)

    # --- functional updates --------------------------------------------------------------
    def with_bowl(self, bowl: BowlState) -> "WorldState":
        return replace(self, bowls=tuple(bowl if b.color == bowl.color else b for b in self.bowls))

    def key(self) -> tuple:
        """A hashable summary for search: everything the judge and the preconditions read."""
        return (
            tuple((b.color, round(b.x, 4), round(b.y, 4), b.contents, b.knocked, b.in_dumbwaiter) for b in self.bowls),
            self.spoon, self.load, self.hand_at, self.door_open, self.lift_started, self.dumbwaiter,
            tuple(sorted(self.scoops().items())), len(self.spills), bool(self.door_ops), self.starts > 0,
        )


def initial_state(task: Task) -> WorldState:
    bowls = tuple(
        BowlState(
            color=b.color,
            x=b.x,
            y=b.y,
            tofu=b.tofu,
            contents=tuple(sorted((t.name, t.amount) for t in b.toppings if t.amount > 0)),
        )
        for b in task.bowls
    )
    return WorldState(bowls=bowls)
