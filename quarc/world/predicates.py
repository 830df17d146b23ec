"""The paper's seven predicates, as pure functions of a :class:`WorldState` and the layout.

``reachable`` asks the layout's reach model; the MuJoCo world supplies one computed from inverse
kinematics along the skill's path, the symbolic world the calibrated distances of
:mod:`quarc.world.layout`.
"""

from __future__ import annotations

from quarc.world.layout import DEFAULT_LAYOUT, Layout
from quarc.world.state import HAND, BowlState, WorldState

PREDICATES = (
    "spoon_on_hand",
    "food_on_hand",
    "dumbwaiter_opened",
    "close_to_target",
    "obstacle_blocked_holder",
    "obstacle_blocked_dumbwaiter",
    "reachable",
)


def spoon_on_hand(s: WorldState) -> bool:
    """True if the robot is holding the spoon."""
    return s.spoon == HAND


def food_on_hand(s: WorldState) -> bool:
    """True if the spoon in the gripper carries food."""
    return s.spoon == HAND and s.load is not None


def dumbwaiter_opened(s: WorldState) -> bool:
    """True if the dumbwaiter door is not fully closed."""
    return s.door_open


def target(s: WorldState) -> BowlState | None:
    """The bowl the end effector is at, if it is still usable on the table."""
    if s.hand_at is None:
        return None
    b = s.bowl(s.hand_at)
    if b is None or not b.on_table or b.knocked:
        return None
    return b


def close_to_target(s: WorldState, color: str | None = None) -> bool:
    """True if the end effector is at a bowl (at the ``color`` bowl, when given)."""
    b = target(s)
    return b is not None and (color is None or b.color == color)


def holder_blockers(s: WorldState, layout: Layout = DEFAULT_LAYOUT) -> list[str]:
    return [b.color for b in s.table_bowls if layout.blocks_holder(b.x, b.y)]


def door_blockers(s: WorldState, layout: Layout = DEFAULT_LAYOUT) -> list[str]:
    return [b.color for b in s.table_bowls if layout.blocks_door(b.x, b.y)]


def obstacle_blocked_holder(s: WorldState, layout: Layout = DEFAULT_LAYOUT) -> bool:
    """True if a bowl stands where the arm must pass to take or return the spoon."""
    return bool(holder_blockers(s, layout))


def obstacle_blocked_dumbwaiter(s: WorldState, layout: Layout = DEFAULT_LAYOUT) -> bool:
    """True if a bowl stands in the area the dumbwaiter door sweeps when it opens."""
    return bool(door_blockers(s, layout))


def reachable(s: WorldState, skill: str, layout: Layout = DEFAULT_LAYOUT, color: str | None = None) -> bool:
    """True if ``skill`` can be executed at the bowl ``color`` (default: the bowl the hand is at)."""
    b = s.bowl(color) if color is not None else target(s)
    if b is None or not b.on_table or b.knocked:
        return False
    return layout.reachable(skill, b.x, b.y)


def evaluate(s: WorldState, layout: Layout = DEFAULT_LAYOUT) -> dict[str, bool]:
    """All seven predicates for the current state (``reachable``: scooping at the current bowl)."""
    return {
        "spoon_on_hand": spoon_on_hand(s),
        "food_on_hand": food_on_hand(s),
        "dumbwaiter_opened": dumbwaiter_opened(s),
        "close_to_target": close_to_target(s),
        "obstacle_blocked_holder": obstacle_blocked_holder(s, layout),
        "obstacle_blocked_dumbwaiter": obstacle_blocked_dumbwaiter(s, layout),
        "reachable": reachable(s, "scoop", layout),
    }
