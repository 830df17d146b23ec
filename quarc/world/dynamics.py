"""Effects of the skills on the symbolic state, including what happens when a skill is
executed although its preconditions fail.

``apply(state, skill)`` never raises for a bad skill: an infeasible skill has the physical
outcome a person would expect, and the :class:`Outcome` says which:

- out-of-reach scoop or stir: the spoon catches the near rim and flicks food onto the table
  (spill); out-of-reach drop: the food lands short of the bowl (spill);
- grasping or returning the spoon past a blocking bowl: the arm knocks that bowl over
  (knocked, its food spilled), then completes the grasp or the return;
- returning the spoon with food on it: the food falls beside the holder (spill);
- opening the door into a bowl: the door knocks it over; putting a bowl through the closed door:
  the bowl hits the door and tips over; pulling a bowl onto another: the other is knocked over;
- everything else that cannot be done (scooping with an empty gripper, dropping with an empty
  spoon, opening an open door, an unknown skill, ...) has no effect.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from quarc.tasks.model import TOFU
from quarc.world import predicates as P
from quarc.world import skills as S
from quarc.world.layout import DEFAULT_LAYOUT, Layout
from quarc.world.preconditions import Affordance, check
from quarc.world.state import HAND, HOLDER, BowlState, Load, Spill, Transfer, WorldState

#: Balls a full spoon carries from a full bowl; a less full bowl gives a smaller spoonful.
SPOON_CAPACITY = 40
FULL_BOWL = 800


@dataclass(frozen=True)
class Outcome:
    skill: str
    affordance: Affordance
    effect: str  # what happened, in words
    no_effect: bool = False
    spilled: bool = False
    knocked: tuple[str, ...] = ()

    @property
    def feasible(self) -> bool:
        return self.affordance.feasible

    def to_dict(self) -> dict:
        return {
            "skill": self.skill, "feasible": self.feasible, "effect": self.effect,
            "no_effect": self.no_effect, "spilled": self.spilled, "knocked": list(self.knocked),
            "failures": [f.to_dict() for f in self.affordance.failures],
        }


def scoop_yield(balls: int) -> int:
    """How many balls one scoop lifts from a bowl holding ``balls``."""
    if balls <= 0:
        return 0
    return min(balls, max(1, round(SPOON_CAPACITY * min(1.0, balls / FULL_BOWL))))


def _take(b: BowlState) -> tuple[BowlState, Load]:
    if b.tofu:
        return b, Load(b.color, TOFU, 1)
    topping = b.main_topping
    n = scoop_yield(b.amount_of(topping))
    contents = tuple((t, c - n if t == topping else c) for t, c in b.contents)
    return replace(b, contents=tuple(x for x in contents if x[1] > 0)), Load(b.color, topping, n)


def _give(b: BowlState, load: Load) -> BowlState:
    if b.tofu or load.topping == TOFU:
        return b  # the ledger of transfers records it; tofu bowls keep a tofu body
    d = dict(b.contents)
    d[load.topping] = d.get(load.topping, 0) + load.balls
    return replace(b, contents=tuple(sorted(d.items())))


def _knock(s: WorldState, colors, cause: str) -> WorldState:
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


def _spill_load(s: WorldState, where: str, cause: str) -> WorldState:
    ld = s.load
    what = f"{ld.balls} balls of {ld.topping}" if ld.topping != TOFU else TOFU
    return replace(s, load=None, spills=s.spills + (Spill(what, where, cause),))


def _gripper_blocked(s: WorldState, tgt, preds) -> str | None:
    """Why a skill that takes a bowl with the gripper cannot even start, if it cannot."""
    if s.spoon == HAND:
        return "the gripper holds the spoon and cannot take the rim"
    if tgt is None:
        return "the hand is not at a bowl"
    if "reachable" in preds:
        return f"the {tgt.color} bowl is out of reach"
    return None


def apply(s: WorldState, skill: str, layout: Layout = DEFAULT_LAYOUT) -> tuple[WorldState, Outcome]:
    """Execute ``skill`` (canonical name) in ``s``; return the next state and the outcome."""
    aff = check(s, skill, layout)
    preds = {f.predicate for f in aff.failures}

    def out(state, effect, **kw):
        return state, Outcome(skill, aff, effect, **kw)

    def nothing(why):
        return out(s, f"no effect: {why}", no_effect=True)

    color = S.move_target(skill)
    tgt = P.target(s)

    if color is not None:
        if aff.failures:
            return nothing(aff.failures[0].reason)
        return out(replace(s, hand_at=color), f"the hand is at the {color} bowl")

    if skill == S.GRASP_SPOON:
        if s.spoon == HAND:
            return nothing("the spoon is already in the gripper")
        s2, knocked = s, ()
        if "obstacle_blocked_holder" in preds:
            knocked = tuple(P.holder_blockers(s, layout))
            s2 = _knock(s, knocked, "the arm hit it on the way to the tool holder")
        s2 = replace(s2, spoon=HAND, hand_at=None)
        eff = "the spoon is in the gripper" + (f"; the arm knocked over the {', '.join(knocked)} bowl" if knocked else "")
        return out(s2, eff, spilled=bool(knocked), knocked=knocked)

    if skill == S.PUT_SPOON_BACK:
        if s.spoon != HAND:
            return nothing("the gripper is not holding the spoon")
        s2, knocked, spilled, eff = s, (), False, "the spoon is back in the tool holder"
        if s.load is not None:
            s2 = _spill_load(s2, "beside the tool holder", "the spoon was put back with food on it")
            spilled, eff = True, eff + "; the food on it fell beside the holder"
        if "obstacle_blocked_holder" in preds:
            knocked = tuple(P.holder_blockers(s, layout))
            s2 = _knock(s2, knocked, "the arm hit it on the way to the tool holder")
            spilled, eff = True, eff + f"; the arm knocked over the {', '.join(knocked)} bowl"
        return out(replace(s2, spoon=HOLDER, load=None, hand_at=None), eff, spilled=spilled, knocked=knocked)

    if skill in (S.SCOOP, S.STIR):
        if s.spoon != HAND:
            return nothing("the gripper is not holding the spoon")
        if tgt is None:
            return nothing("the hand is not at a bowl")
        if skill == S.SCOOP and s.load is not None:
            return nothing("the spoon is already full")
        if not tgt.has_food:
            return nothing(f"the {tgt.color} bowl is empty")
        if "reachable" in preds:
            b2, ld = _take(tgt)
            s2 = s.with_bowl(b2)
            s2 = replace(s2, spills=s2.spills + (Spill(
                f"{ld.balls} balls of {ld.topping}" if ld.topping != TOFU else TOFU,
                f"on the table in front of the {tgt.color} bowl",
                f"the {tgt.color} bowl was too far; the spoon caught its rim"),))
            return out(s2, f"the spoon could not reach into the {tgt.color} bowl and flicked food onto the table", spilled=True)
        if skill == S.SCOOP:
            b2, ld = _take(tgt)
            return out(replace(s.with_bowl(b2), load=ld), f"the spoon holds {ld.topping} from the {tgt.color} bowl")
        # stir; a loaded spoon is stirred into this bowl
        if s.load is not None:
            ld = s.load
            s2 = replace(s.with_bowl(_give(tgt, ld)), load=None,
                         transfers=s.transfers + (Transfer(ld.source, tgt.color, ld.topping, ld.balls),))
            return out(s2, f"the food on the spoon was stirred into the {tgt.color} bowl")
        return out(s, f"the {tgt.color} bowl is stirred")

    if skill == S.DROP_FOOD:
        if s.spoon != HAND or s.load is None:
            return nothing("there is no food on the spoon")
        if tgt is None:
            return out(_spill_load(s, "on the table", "food was dropped where there is no bowl"),
                       "the food fell onto the table", spilled=True)
        if "reachable" in preds:
            return out(_spill_load(s, f"short of the {tgt.color} bowl", f"the {tgt.color} bowl was too far"),
                       f"the food landed short of the {tgt.color} bowl", spilled=True)
        ld = s.load
        s2 = replace(s.with_bowl(_give(tgt, ld)), load=None,
                     transfers=s.transfers + (Transfer(ld.source, tgt.color, ld.topping, ld.balls),))
        return out(s2, f"{ld.topping} from the {ld.source} bowl dropped into the {tgt.color} bowl")

    if skill == S.PULL_BOWL_CLOSER:
        why = _gripper_blocked(s, tgt, preds)
        if why:
            return nothing(why)
        s2 = s.with_bowl(replace(tgt, x=layout.staging_xy[0], y=layout.staging_xy[1]))
        knocked = ()
        if "staging_free" in preds:
            knocked = next(f.bowls for f in aff.failures if f.predicate == "staging_free")
            s2 = _knock(s2, knocked, f"the pulled {tgt.color} bowl ran into it")
        eff = f"the {tgt.color} bowl is in the middle of the table"
        if knocked:
            eff += f"; it knocked over the {', '.join(knocked)} bowl"
        return out(s2, eff, spilled=bool(knocked), knocked=knocked)

    if skill in (S.OPEN_DUMBWAITER, S.CLOSE_DUMBWAITER):
        op = "open" if skill == S.OPEN_DUMBWAITER else "close"
        s = replace(s, door_ops=s.door_ops + (op,))
        if op == "open" and s.door_open:
            return nothing("the door is already open")
        if op == "close" and not s.door_open:
            return nothing("the door is already closed")
        if s.spoon == HAND:
            return nothing("the gripper holds the spoon and cannot take the handle")
        if op == "close":
            return out(replace(s, door_open=False, hand_at=None), "the dumbwaiter door is closed")
        knocked = tuple(P.door_blockers(s, layout))
        s2 = _knock(s, knocked, "the dumbwaiter door hit it as it opened")
        eff = "the dumbwaiter door is open" + (f"; it knocked over the {', '.join(knocked)} bowl" if knocked else "")
        return out(replace(s2, door_open=True, hand_at=None), eff, spilled=bool(knocked), knocked=knocked)

    if skill == S.PUT_BOWL_INTO_DUMBWAITER:
        why = _gripper_blocked(s, tgt, preds)
        if why:
            return nothing(why)
        if s.lift_started:
            return nothing("the dumbwaiter has already gone up")
        if s.dumbwaiter is not None:
            return nothing(f"the dumbwaiter already holds the {s.dumbwaiter} bowl")
        if not s.door_open:
            s2 = _knock(s, (tgt.color,), "it was carried into the closed dumbwaiter door")
            return out(s2, f"the {tgt.color} bowl hit the closed door and tipped over", spilled=True, knocked=(tgt.color,))
        s2 = replace(s.with_bowl(replace(tgt, in_dumbwaiter=True)), dumbwaiter=tgt.color, hand_at=None)
        return out(s2, f"the {tgt.color} bowl is in the dumbwaiter")

    if skill == S.START_DUMBWAITER:
        s = replace(s, starts=s.starts + 1)
        if s.lift_started:
            return nothing("the dumbwaiter has already been started")
        what = f"with the {s.dumbwaiter} bowl" if s.dumbwaiter else "empty"
        return out(replace(s, lift_started=True, hand_at=None), f"the dumbwaiter went up {what}")

    if skill == S.DONE:
        return out(s, "done")

    return nothing(f"{skill!r} is not a skill")
