"""The small state changes the symbolic effects are made of: a spoonful taken and given, food
delivered, a load spilled, bowls knocked over."""

from __future__ import annotations

from dataclasses import replace

from quarc.tasks.model import TOFU
from quarc.world.state import BowlState, Load, Spill, Transfer, WorldState

#: Balls a full spoon carries from a full bowl; a less full bowl gives a smaller spoonful.
SPOON_CAPACITY = 40
FULL_BOWL = 800


def scoop_yield(balls: int) -> int:
    """How many balls one scoop lifts from a bowl holding ``balls``."""
    if balls <= 0:
        return 0
    return min(balls, max(1, round(SPOON_CAPACITY * min(1.0, balls / FULL_BOWL))))


def load_words(ld: Load) -> str:
    return f"{ld.balls} balls of {ld.topping}" if ld.topping != TOFU else TOFU


def take(b: BowlState, balls: int | None = None) -> tuple[BowlState, Load]:
    """A spoonful out of ``b`` (``balls`` of it, when fewer than a full scoop stay on the spoon):
    the bowl after, and the load."""
    if b.tofu:
        return b, Load(b.color, TOFU, 1)
    topping = b.main_topping
    n = scoop_yield(b.amount_of(topping)) if balls is None else balls
    contents = tuple((t, c - n if t == topping else c) for t, c in b.contents)
    return replace(b, contents=tuple(x for x in contents if x[1] > 0)), Load(b.color, topping, n)


def give(b: BowlState, load: Load) -> BowlState:
    if b.tofu or load.topping == TOFU:
        return b  # the ledger of transfers records it; tofu bowls keep a tofu body
    d = dict(b.contents)
    d[load.topping] = d.get(load.topping, 0) + load.balls
    return replace(b, contents=tuple(sorted(d.items())))


def deliver(s: WorldState, into: BowlState) -> WorldState:
    """The load on the spoon goes into the bowl ``into`` (a transfer)."""
    ld = s.load
    return replace(s.with_bowl(give(into, ld)), load=None,
                   transfers=s.transfers + (Transfer(ld.source, into.color, ld.topping, ld.balls),))


def knock(s: WorldState, colors, cause: str) -> WorldState:
    """The bowls ``colors`` are knocked over: their food is spilled with them."""
    for c in colors:
        b = s.bowl(c)
        if b is None or b.knocked:
            continue
        what = f"the {c} bowl"
        if b.has_food:
            what += f" and its {b.main_topping if b.tofu else ', '.join(t for t, _ in b.contents)}"
        s = s.with_bowl(replace(b, knocked=True, contents=()))
        s = replace(s, spills=s.spills + (Spill(what, "knocked over onto the table", cause),))
        if s.hand_at == c:
            s = replace(s, hand_at=None)
    return s


def spill_load(s: WorldState, where: str, cause: str) -> WorldState:
    """The load on the spoon ends ``where``."""
    return replace(s, load=None, spills=s.spills + (Spill(load_words(s.load), where, cause),))
