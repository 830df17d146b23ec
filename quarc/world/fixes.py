"""Truthful feedback: every fix an affordance failure proposes is one the skill set can carry out.

A :class:`~quarc.world.affordance.Failure` of a precondition names its fix in ``remedy`` (the
skills, in order). :func:`truthful` checks that fix in the symbolic model from the state at hand:
each named skill must be feasible when its turn comes (a move to a bowl named by its role, such
as "the bowl to scoop from", may go to any bowl on the table), and afterwards the failed
condition must hold, read off the resulting state (:func:`resolved`: the same bowl at hand and
within reach; the blocking bowl out of the way; the staging spot free with the bowl to pull
still on the table; ...). A fix that passes stays as it is. Otherwise a breadth-first search of feasible
skills looks for another way to remove the condition (states told apart by what preconditions
read, not by amounts of food; at most :data:`DEPTH` skills and :data:`STATES` states); the fix
then names that way, or says that no skill can undo the condition (the search visited every
state) or that no fix of at most :data:`DEPTH` skills exists (a limit stopped it).
Failures whose skill would do nothing new (``moot``: the door is already open) and those already
marked ``final`` are left as they are.

The search runs only when a claimed fix is false, on failures a planner is shown (the oracle's
search checks preconditions without it).
"""

from __future__ import annotations

from collections import deque
from dataclasses import replace

from quarc.tasks import skills as S
from quarc.world import predicates as P
from quarc.world.affordance import ANY_MOVE, FINAL, Affordance, Failure
from quarc.world.layout import Layout
from quarc.world.state import WorldState

#: The longest other fix the search looks for, in skills.
DEPTH = 30
#: The most states one such search visits.
STATES = 5000
#: What a fix says when the search met neither limit and found no way.
UNDOABLE = FINAL
#: What it says when a limit stopped the search first.
NO_SHORT = f"no fix of at most {DEPTH} skills exists"


def _shape(s: WorldState) -> tuple:
    """What the preconditions read of ``s`` (where the bowls are, which hold food, the spoon and
    its load, the hand, the door, the dumbwaiter), not how much food: the search's states."""
    return (tuple((b.color, round(b.x, 4), round(b.y, 4), b.has_food, b.knocked, b.in_dumbwaiter) for b in s.bowls),
            s.spoon, s.load is not None and s.load.source, s.hand_at, s.door_open, s.lift_started, s.dumbwaiter)


def raw_check(s: WorldState, skill: str, layout: Layout) -> Affordance:
    """The preconditions of ``skill`` in ``s``, with the fixes as the specs word them."""
    from quarc.world.specs import spec_for  # the specs import preconditions, which imports this module
    from quarc.world.specs.base import Situation, not_a_skill  # (a cycle at load time): imported when used

    spec = spec_for(skill)
    if spec is None:
        return Affordance(skill, (not_a_skill(skill),))
    return spec.check(Situation.of(skill, s, layout))


def _step(s: WorldState, skill: str, layout: Layout) -> WorldState | None:
    """The state after ``skill`` if it is feasible in ``s``, else None."""
    from quarc.world.dynamics import apply  # dynamics runs the specs (the same cycle): imported when used

    aff = raw_check(s, skill, layout)
    return apply(s, skill, layout, aff)[0] if aff.feasible else None


def _usable(s: WorldState, color: str | None) -> bool:
    b = s.bowl(color) if color is not None else None
    return b is not None and b.on_table and not b.knocked


def resolved(f: Failure, before: WorldState, after: WorldState, layout: Layout) -> bool:
    """Whether the condition ``f`` (a failure in ``before``) names holds in ``after``, read off
    the state itself (not through the skill's needs, whose guards would make a condition hold
    vacuously: with the spoon put back, "the spoon is empty" is no longer checked)."""
    p = f.predicate
    if p == "spoon_on_hand":
        return P.spoon_on_hand(after) != P.spoon_on_hand(before)
    if p == "food_on_hand":
        return P.food_on_hand(after) != P.food_on_hand(before)
    if p == "close_to_target":
        return P.target(after) is not None
    if p == "bowl_has_food":
        t = P.target(after)
        return t is not None and t.has_food
    if p == "reachable":
        t = P.target(after)
        return t is not None and bool(f.bowls) and t.color == f.bowls[0] and layout.reachable(f.skill, t.x, t.y)
    if p in ("obstacle_blocked_holder", "obstacle_blocked_dumbwaiter"):
        blockers = P.holder_blockers(after, layout) if p == "obstacle_blocked_holder" else P.door_blockers(after, layout)
        return bool(f.bowls) and f.bowls[0] not in blockers
    if p == "staging_free":
        t = before.hand_at
        return _usable(after, t) and not any(
            b.color != t and layout.staging_distance(b.x, b.y) < layout.staging_clearance for b in after.table_bowls)
    if p == "dumbwaiter_opened" and not before.door_open:
        return after.door_open
    return False  # the others are final or moot


def follow(s: WorldState, remedy, layout: Layout) -> list[WorldState]:
    """The states that following ``remedy`` from ``s`` can end in (every skill feasible on the
    way; :data:`ANY_MOVE` tried at every bowl on the table); [] when it cannot be followed."""
    states = [s]
    for skill in remedy:
        nxt = []
        for st in states:
            options = [S.move_skill(b.color) for b in st.table_bowls] if skill == ANY_MOVE else [skill]
            nxt += [s2 for k in options if (s2 := _step(st, k, layout)) is not None]
        states = nxt
        if not states:
            return []
    return states


def holds(f: Failure, s: WorldState, layout: Layout) -> bool:
    """Whether the fix ``f`` names, followed from ``s``, removes its condition."""
    return f.remedy is not None and any(resolved(f, s, e, layout) for e in follow(s, f.remedy, layout))


def _skills(s: WorldState) -> list[str]:
    return [S.GRASP_SPOON, *(S.move_skill(b.color) for b in s.table_bowls), S.SCOOP, S.DROP_FOOD,
            S.PUT_SPOON_BACK, S.PULL_BOWL_CLOSER, S.OPEN_DUMBWAITER, S.PUT_BOWL_INTO_DUMBWAITER,
            S.CLOSE_DUMBWAITER, S.START_DUMBWAITER]


def search_way(f: Failure, s: WorldState, layout: Layout, depth: int = DEPTH,
               states: int = STATES) -> tuple[tuple[str, ...] | None, bool]:
    """(a shortest list of feasible skills from ``s`` after which the condition of ``f`` holds,
    or None; whether "None" is proved: every state reachable by feasible skills was visited,
    neither ``depth`` skills nor ``states`` states stopped the search)."""
    queue: deque[tuple[WorldState, tuple[str, ...]]] = deque([(s, ())])
    seen = {_shape(s)}
    proved = True
    while queue:
        st, plan = queue.popleft()
        if len(plan) >= depth:
            proved = False
            continue
        for skill in _skills(st):
            s2 = _step(st, skill, layout)
            if s2 is None or _shape(s2) in seen:
                continue
            if resolved(f, s, s2, layout):
                return (*plan, skill), True
            seen.add(_shape(s2))
            if len(seen) > states:
                return None, False
            queue.append((s2, (*plan, skill)))
    return None, proved


def another_way(f: Failure, s: WorldState, layout: Layout) -> tuple[str, ...] | None:
    """The fix :func:`search_way` finds, if any."""
    return search_way(f, s, layout)[0]


def words(remedy, hand: str | None = None) -> str:
    """The skills of a fix in words: "move to the red bowl, pull it closer, then grasp the spoon"."""
    parts = []
    for skill in remedy:
        c = S.move_target(skill)
        if c is not None:
            parts.append(f"move to the {c} bowl")
            hand = c
            continue
        it = "it" if parts and parts[-1].startswith("move to") else (f"the {hand} bowl" if hand else "the bowl")
        parts.append({
            S.PULL_BOWL_CLOSER: f"pull {it} closer to the middle of the table",
            S.PUT_BOWL_INTO_DUMBWAITER: f"put {it} into the dumbwaiter",
            S.SCOOP: f"scoop from {it}", S.DROP_FOOD: f"drop the food into {it}",
            S.GRASP_SPOON: "grasp the spoon", S.PUT_SPOON_BACK: "put the spoon back",
            S.OPEN_DUMBWAITER: "open the dumbwaiter", S.CLOSE_DUMBWAITER: "close the dumbwaiter",
            S.START_DUMBWAITER: "start the dumbwaiter",
        }.get(skill, skill))
        if skill in (S.GRASP_SPOON, S.PUT_SPOON_BACK, S.OPEN_DUMBWAITER, S.CLOSE_DUMBWAITER,
                     S.START_DUMBWAITER, S.PUT_BOWL_INTO_DUMBWAITER):
            hand = None
    if len(parts) == 1:
        return parts[0]
    return ", ".join(parts[:-1]) + ", then " + parts[-1]


def _final_fix(f: Failure, s: WorldState, proved: bool) -> str:
    head = UNDOABLE if proved else NO_SHORT
    if f.predicate == "staging_free" and s.hand_at is not None:
        return f"{head}: leave the {s.hand_at} bowl where it is"
    if f.fix.startswith("choose "):
        return f"{head}: {f.fix}"
    return f"{head}: choose another skill"


_CACHE: dict = {}  # (affordance, state, id(layout)) -> (layout, answer): a check is often asked twice


def truthful(aff: Affordance, s: WorldState, layout: Layout) -> Affordance:
    """``aff`` (the preconditions of its skill in ``s``) with every fix true in ``s``."""
    if aff.feasible:
        return aff
    key = (aff, s, id(layout))
    hit = _CACHE.get(key)
    if hit is not None and hit[0] is layout:
        return hit[1]
    if len(_CACHE) > 256:
        _CACHE.clear()
    answer = _truthful(aff, s, layout)
    _CACHE[key] = (layout, answer)
    return answer


def _truthful(aff: Affordance, s: WorldState, layout: Layout) -> Affordance:
    out = []
    for f in aff.failures:
        if f.moot or f.final or holds(f, s, layout):
            out.append(f)
            continue
        alt, proved = search_way(f, s, layout)
        if alt is not None:
            out.append(replace(f, fix=f"{words(alt, s.hand_at)} first", remedy=alt))
        else:
            out.append(replace(f, fix=_final_fix(f, s, proved), remedy=None, final=True))
    return Affordance(aff.skill, tuple(out))
