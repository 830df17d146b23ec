"""Which of the paper's constraints a task's layout, goal and words actually pose.

The compositional tier (``quarc-plus``) tags every task with the constraints it combines
(:data:`quarc.tasks.model.CONSTRAINTS`); :func:`posed` reads them off the task itself, so that a
tag can be checked against the scene instead of being taken on trust:

- ``reach``: a bowl the goal scoops from (or drops into) is beyond the skill's reach at the start;
- ``holder``: a bowl blocks the tool holder at the start;
- ``door``: the goal needs the dumbwaiter and a bowl stands in the door's sweep at the start;
- ``quantity``: a bowl the goal scoops from shares its topping with another bowl holding a
  different amount, and is the fuller of them;
- ``relative``: the instruction names a bowl by a spatial phrase and a bowl the goal uses has a
  look-alike (the same food) on the table, so that the food alone does not pick it out;
- ``multi``: the instruction holds two or more orders (scoops of different keys, or a scoop and a
  bowl sent up that received nothing).
"""

from __future__ import annotations

import re

from quarc.tasks import skills as S
from quarc.tasks.model import Task
from quarc.world import predicates as P
from quarc.world.goal import Goal, goal_for
from quarc.world.layout import DEFAULT_LAYOUT, Layout
from quarc.world.state import initial_state

#: Words that name a bowl by where it stands.
SPATIAL = re.compile(
    r"\b(between|nearest|closest|furthest|farthest|leftmost|rightmost|next to|beside|middle|centre|center|"
    r"second\b[^.;]{0,40}?\bfrom)\b", re.IGNORECASE)


def orders(goal: Goal) -> int:
    """The number of orders the goal holds: one per scoop key, one for a bowl sent up empty-handed."""
    n = len(goal.scoops)
    targets = {k[1] for k, _ in goal.scoops}
    if goal.dumbwaiter is not None and goal.dumbwaiter not in targets:
        n += 1
    return n


def posed(task: Task, layout: Layout = DEFAULT_LAYOUT, goal: Goal | None = None) -> set[str]:
    """The constraints ``task`` poses (a subset of ``CONSTRAINTS``)."""
    goal = goal or goal_for(task, layout)
    s = initial_state(task)
    out: set[str] = set()
    sources = {k[0] for k, _ in goal.scoops}
    targets = {k[1] for k, _ in goal.scoops}
    for c in sources:
        b = s.bowl(c)
        if b is not None and not layout.reachable(S.SCOOP, b.x, b.y):
            out.add("reach")
    for c in targets:
        b = s.bowl(c)
        if b is not None and not layout.reachable(S.DROP_FOOD, b.x, b.y):
            out.add("reach")
    if P.obstacle_blocked_holder(s, layout):
        out.add("holder")
    if goal.uses_door and P.obstacle_blocked_dumbwaiter(s, layout):
        out.add("door")
    for (src, _dst, top), _n in goal.scoops:
        amounts = [b.amount_of(top) for b in s.bowls if b.amount_of(top) > 0]
        mine = s.bowl(src).amount_of(top)
        if len(amounts) > 1 and len(set(amounts)) > 1 and mine == max(amounts):
            out.add("quantity")
    if SPATIAL.search(task.instruction):
        labels = [b.food_label for b in task.bowls]
        used = sources | targets | ({goal.dumbwaiter} if goal.dumbwaiter else set())
        if any(labels.count(task.bowl(c).food_label) > 1 for c in used):
            out.add("relative")
    if orders(goal) >= 2:
        out.add("multi")
    return out
