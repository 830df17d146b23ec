"""The seeded generator of the compositional tier ``quarc-plus``: every task combines two or more
of the paper's constraints and is tagged with them (``Task.constraints``).

A task is composed from a set of constraints (:data:`COMBOS`, by category: the category names
the constraint the task is mainly about): a far source bowl (``reach``), a bowl blocking the tool
holder (``holder``), a bowl in the dumbwaiter door's sweep with delivery by dumbwaiter
(``door``), the fuller of two bowls of one topping, fuller by a difference the camera shows
(``quantity``: 4 to 6.5 times the balls, and the image check of :mod:`quarc.world.perceptible`), a bowl
named by a spatial phrase among look-alikes (``relative``, :mod:`quarc.suites.plus_phrases`), two
orders in one instruction (``multi``); counts of up to three scoops and four or five bowls where
the table allows.

The scene has one staging spot in the middle of the table, so a reference pulls at most one
bowl there; when a bowl blocks the holder and another bowl must be pulled too (a far source, a
bowl in the door's sweep), the blocker is sent up in the dumbwaiter instead (an order of its
own: such a task is also ``multi``).

Each task is verified like the ``quarc`` suite's (:func:`quarc.suites.verify.verify`: reference
succeeds, the oracle needs no more steps, the budget fits the words) and, for each constraint,
its typical mistake fails: scooping the far bowl without pulling it, taking the spoon past the
blocker, opening the door into a bowl, taking from the less full bowl, using the runner-up of the
spatial phrase, leaving out one of the orders, one scoop too few. Its tags must be exactly the
constraints its scene poses (:func:`quarc.world.constraints.posed`), and it must be decidable
from what the planner is given (:func:`quarc.world.perceptible.fairness_problem`: an amount it is
named by shows in the image, no left or right without whose, the scene facts it needs stated in
the suite's knowledge, :data:`KNOWLEDGE`).

Version 2 (README, "QuARC+"): the less full bowl of a ``quantity`` pair holds 4 to 6.5 times
fewer balls (version 1: 20-30% fewer, which the image does not show), spatial phrases say "the
robot's left" and "closest to the robot" (version 1: "your left", "closest to you"), and the suite
states the scene facts. The random draws are those of version 1, so every task keeps its id,
layout and reference.
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass, field, replace
from enum import Enum

from quarc.suites.generator import (MIN_GAP, _bowl, _dumbwaiter_tail, _Palette, _scoop_steps, _spot, _spot_where, draw_tasks,
                                  raw_task, signature)
from quarc.suites.plus_phrases import Phrase, phrases
from quarc.suites.verify import MIN_HANDLED_RADIUS, Reject, verify
from quarc.tasks import skills as S
from quarc.tasks.model import CONSTRAINTS, Bowl, Category, Task
from quarc.tasks.v1 import parse_task
from quarc.world.constraints import posed
from quarc.world.goal import goal_for
from quarc.world.layout import DEFAULT_LAYOUT, Layout
from quarc.world.perceptible import SCENE_FACTS, fairness_problem

#: The version of the tier's output (written into the suite; the built-in file is seed 0).
PLUS_VERSION = 2
#: The constraint sets drawn per category (each task draws one, uniformly).
COMBOS = {
    Category.SEMANTIC: [("multi", "holder"), ("multi", "door"), ("multi", "reach"), ("multi", "quantity")],
    Category.QUANTITY: [("quantity", "door"), ("quantity", "holder"), ("quantity", "reach"), ("quantity", "relative"),
                        ("quantity", "multi")],
    Category.REACHABILITY: [("reach", "relative"), ("reach", "quantity"), ("reach", "multi"), ("reach", "holder")],
    Category.RELATIVE: [("relative", "holder"), ("relative", "door"), ("relative", "reach"), ("relative", "quantity")],
    Category.COLLISION: [("holder", "multi"), ("door", "multi"), ("holder", "quantity"), ("door", "quantity"),
                         ("door", "relative"), ("holder", "door")],
}
#: The fuller bowl of a ``quantity`` pair holds this many times the other's balls (version 1:
#: 1.2-1.3, which the camera does not show; docs/WORLD.md, "What the camera shows of an amount").
AMOUNT_RATIO = (4.0, 6.5)
#: The scene facts the suite states (its file's ``knowledge``; quarc.world.perceptible.SCENE_FACTS).
KNOWLEDGE = tuple(SCENE_FACTS.items())
NORMAL = {"x": (0.33, 0.66), "y": (-0.26, 0.30)}
NORMAL_REACH = 0.68  # inside the scoop reach (0.70 m), with a margin


@dataclass
class Order:
    src: Bowl
    dst: Bowl
    n: int

    @property
    def topping(self) -> str:
        return self.src.toppings[0].name


@dataclass
class Plan:
    """The reference, in parts that the typical mistakes change."""

    door_pull: Bowl | None = None
    removal: Bowl | None = None  # a bowl sent up before the spoon is taken
    pull: Bowl | None = None  # the holder blocker or the far source, pulled to the middle
    orders: list[Order] = field(default_factory=list)
    send: Bowl | None = None  # the filled bowl sent up at the end

    def steps(self, spoon_first: bool = False) -> list[str]:
        out: list[str] = []
        if self.door_pull:
            out += [S.move_skill(self.door_pull.color), S.PULL_BOWL_CLOSER]
        removal = [S.OPEN_DUMBWAITER, S.move_skill(self.removal.color), S.PUT_BOWL_INTO_DUMBWAITER,
                   S.CLOSE_DUMBWAITER, S.START_DUMBWAITER] if self.removal else []
        if not spoon_first:
            out += removal
        if self.pull:
            out += [S.move_skill(self.pull.color), S.PULL_BOWL_CLOSER]
        out.append(S.GRASP_SPOON)
        for o in self.orders:
            out += _scoop_steps(o.src.color, o.dst.color, o.n)
        out.append(S.PUT_SPOON_BACK)
        if spoon_first:
            out += removal
        if self.send:
            out += _dumbwaiter_tail(self.send.color)
        return out + [S.DONE]


class Scene:
    def __init__(self, rng: random.Random, layout: Layout):
        self.rng, self.layout = rng, layout
        self.pal = _Palette(rng)
        self.bowls: list[Bowl] = []
        self.pulls = True  # whether the reference pulls a bowl to the staging spot (kept free then)
        self.uses_door = True  # whether the reference opens the door (its sweep kept free then)

    def clear(self, px: float, py: float) -> bool:
        """Whether a bowl can stand at (px, py): apart from the others, clear of the holder, and of
        the staging spot and the door's sweep when the reference uses them."""
        lay = self.layout
        if any(math.hypot(px - b.x, py - b.y) < MIN_GAP for b in self.bowls):
            return False
        if lay.holder_distance(px, py) < lay.holder_block_radius + 0.04:
            return False
        if self.uses_door and lay.door_clearance(px, py) < 0.03:
            return False
        if self.pulls and lay.staging_distance(px, py) < lay.staging_clearance + 0.03:
            return False
        return math.hypot(px, py) >= 0.33

    def add(self, xy, topping=None, amount=1600, tofu=False) -> Bowl:
        b = _bowl(self.rng, self.pal.color(), xy, topping, amount, tofu)
        self.bowls.append(b)
        return b

    def normal(self, reach: float = NORMAL_REACH, x=NORMAL["x"], min_radius: float = 0.0) -> tuple[float, float]:
        """A free spot within ``reach`` of the base (default: scooping reach); packed towards the
        bowls already placed (drawn among the tighter third of the free spots), so that four or
        five bowls fit. The staging spot is kept free when the reference pulls a bowl there."""
        free = []
        for _ in range(300):
            px, py = round(self.rng.uniform(*x), 3), round(self.rng.uniform(*NORMAL["y"]), 3)
            if min_radius <= math.hypot(px, py) <= reach and self.clear(px, py):
                near = min((math.hypot(px - b.x, py - b.y) for b in self.bowls), default=0.0)
                free.append((near, px, py))
        if not free:
            raise Reject("no free spot")
        free.sort()
        _, px, py = self.rng.choice(free[:max(1, len(free) // 3)])
        return px, py

    def distractor(self) -> tuple[float, float]:
        """A free spot anywhere the arm can see and move to (a bowl no order uses)."""
        return self.normal(reach=self.layout.reach_of(S.MOVE_TO_BOWL)[1] - 0.05, x=(0.33, 0.80))

    def far(self) -> tuple[float, float]:
        lay = self.layout
        xy = _spot(self.rng, self.bowls, lay, x=(0.715, 0.78), y=(-0.16, 0.16), allow_staging=True)
        if math.hypot(*xy) < lay.reach_of(S.SCOOP)[1] + 0.012:
            raise Reject("not far enough")
        return xy

    def holder(self) -> tuple[float, float]:
        lay = self.layout

        def pred(px, py):
            d = lay.holder_distance(px, py)
            return 0.10 <= d <= 0.13 and math.hypot(px, py) >= MIN_HANDLED_RADIUS + 0.005 and py >= -0.27
        return _spot_where(self.rng, self.bowls, pred, x=(0.30, 0.52), y=(-0.27, -0.22))

    def door(self) -> tuple[float, float]:
        lay = self.layout

        def pred(px, py):
            return (lay.door_clearance(px, py) < -0.03 and lay.reachable(S.PULL_BOWL_CLOSER, px, py)
                    and math.hypot(px, py) >= MIN_HANDLED_RADIUS + 0.005)
        return _spot_where(self.rng, self.bowls, pred, x=(0.44, 0.64), y=(0.26, 0.34))

    def line(self) -> tuple[tuple[float, float], tuple[float, float], tuple[float, float]] | None:
        """Three free spots in a row (two anchors and the one between them): across the table
        near the robot, or along it beside the holder's approach."""
        for _ in range(60):
            if self.rng.random() < 0.5:
                x = self.rng.uniform(0.33, 0.40)
                a = (round(x + self.rng.uniform(-0.01, 0.01), 3), round(self.rng.uniform(-0.17, -0.13), 3))
                c = (round(x + self.rng.uniform(-0.01, 0.01), 3), round(self.rng.uniform(0.23, 0.28), 3))
            else:
                y = self.rng.uniform(-0.19, -0.15) if self.pulls else self.rng.uniform(-0.19, 0.05)
                a = (round(self.rng.uniform(0.33, 0.36), 3), round(y + self.rng.uniform(-0.01, 0.01), 3))
                c = (round(self.rng.uniform(0.74, 0.78), 3), round(y + self.rng.uniform(-0.01, 0.01), 3))
            m = (round((a[0] + c[0]) / 2 + self.rng.uniform(-0.015, 0.015), 3),
                 round((a[1] + c[1]) / 2 + self.rng.uniform(-0.015, 0.015), 3))
            keep = list(self.bowls)
            ok = True
            for p in (a, c, m):
                if not self.clear(*p):
                    ok = False
                    break
                self.bowls.append(Bowl("_", "_", p[0], p[1]))
            self.bowls[:] = keep
            if ok:
                return a, m, c
        return None


def _count(rng, n: int) -> str:
    w = rng.choice({1: ["a", "one", "a single"], 2: ["two"], 3: ["three"]}[n])
    return f"{w} {rng.choice(['scoop', 'spoonful'])}{'s' if n > 1 else ''}"


def _noun(b: Bowl) -> str:
    if b.tofu:
        return "bowl of tofu pudding"
    return f"bowl of {b.toppings[0].name}" if b.toppings else "empty bowl"


#: Version 1's ratio, still drawn (and mapped onto :data:`AMOUNT_RATIO`), so that every other draw
#: of a seed stays the same.
_V1_RATIO = (1.2, 1.3)


def _close_amounts(rng) -> tuple[int, int]:
    """(fuller, less full) amounts of a ``quantity`` pair: version 1's draw (the same calls of
    ``rng``), its ratio mapped linearly from 1.2-1.3 onto :data:`AMOUNT_RATIO`."""
    for _ in range(50):
        full = rng.choice([1300, 1400, 1500, 1600, 1700])
        ratio = rng.uniform(*_V1_RATIO)
        v1_low = int(round(full / ratio / 10.0)) * 10
        if _V1_RATIO[0] <= full / v1_low <= _V1_RATIO[1]:
            lo, hi = AMOUNT_RATIO
            mapped = lo + (ratio - _V1_RATIO[0]) / (_V1_RATIO[1] - _V1_RATIO[0]) * (hi - lo)
            return full, int(round(full / mapped / 10.0)) * 10
    raise Reject("no close amounts")


class Role(str, Enum):
    """What a bowl placed in a special spot (or named by the spatial phrase) is in the orders."""

    SOURCE = "source"  # the first order's source
    TARGET = "target"  # the first order's target
    TARGET2 = "target2"  # the second order's target
    OTHER = "other"  # no order's bowl


@dataclass(frozen=True)
class Combo:
    """The constraints a draft combines, and what follows from them for the reference."""

    multi: bool
    far: bool
    holder: bool
    door: bool
    quantity: bool
    relative: bool

    @classmethod
    def of(cls, want: set) -> Combo:
        return cls("multi" in want, "reach" in want, "holder" in want, "door" in want, "quantity" in want,
                   "relative" in want)

    @property
    def removal(self) -> bool:
        """The holder blocker is sent up in the dumbwaiter (another bowl must be pulled too)."""
        return self.holder and (self.far or self.door)

    @property
    def blocker(self) -> bool:
        """A bowl blocks the holder and is pulled to the staging spot."""
        return self.holder and not self.removal


@dataclass
class Draft:
    """A task being composed: the scene, the reference's parts, and the bowls the orders use."""

    combo: Combo
    want: set
    sc: Scene
    plan: Plan
    send: bool  # the filled bowl goes up in the dumbwaiter
    rel_role: Role | None  # the bowl the relative phrase names (source or target), if any
    top1: str  # the first order's topping
    src1: Bowl | None = None
    dst1: Bowl | None = None
    src2: Bowl | None = None
    dst2: Bowl | None = None
    twin: Bowl | None = None  # the less full bowl of a quantity pair
    low: int | None = None  # its amount, drawn with the fuller one's
    cands: list[Bowl] = field(default_factory=list)  # the relative phrase's look-alikes
    phrase: Phrase | None = None


def _start(rng: random.Random, layout: Layout, tags: tuple[str, ...]) -> Draft:
    """The draft's decisions before any bowl is placed: what is sent up, what the phrase names."""
    want = set(tags)
    sc = Scene(rng, layout)
    c = Combo.of(want)
    if c.removal:
        want.add("multi")
    sc.pulls = c.far or c.holder or c.door
    #: the filled bowl goes up in the dumbwaiter: always with the door constraint, sometimes else
    send = (c.door and not c.removal) or (not (c.removal or c.holder or c.far) and rng.random() < 0.15)
    sc.uses_door = send or c.removal
    # the relative phrase names the source (topping look-alikes) or the target (tofu look-alikes)
    rel_role = None
    if c.relative:
        rel_role = Role.SOURCE if c.far else (Role.TARGET if c.quantity else rng.choice([Role.SOURCE, Role.TARGET]))
    return Draft(c, want, sc, Plan(), send, rel_role, sc.pal.topping())


def _other_bowl(sc: Scene, xy) -> Bowl:
    """A bowl no order uses: of a fresh topping, or empty or of tofu pudding."""
    if sc.rng.random() < 0.5:
        return sc.add(xy, sc.pal.topping(), 1600)
    return sc.add(xy, tofu=sc.rng.random() < 0.5)


def _place_role(d: Draft, xy, role: Role) -> Bowl:
    """The bowl at ``xy`` in ``role``, recorded as that order's bowl."""
    rng, sc = d.sc.rng, d.sc
    if role is Role.SOURCE:
        d.src1 = sc.add(xy, d.top1, 1600)
        return d.src1
    if role is Role.TARGET:
        d.dst1 = sc.add(xy, tofu=rng.random() < 0.7)
        return d.dst1
    if role is Role.TARGET2:
        d.dst2 = sc.add(xy, tofu=rng.random() < 0.6)
        return d.dst2
    return _other_bowl(sc, xy)


def _draw_roles(d: Draft) -> tuple[Role | None, Role | None]:
    """The roles of the holder blocker and of the bowl in the door's sweep (None: no such bowl)."""
    rng, c = d.sc.rng, d.combo
    blocker = door = None
    if c.blocker:
        blocker = rng.choice([Role.TARGET, Role.TARGET, Role.SOURCE, Role.OTHER] if not (c.quantity or c.relative)
                             else [Role.TARGET, Role.OTHER])
        if c.multi:
            blocker = rng.choice([Role.TARGET, Role.TARGET2, Role.OTHER])
    if c.door:
        door = rng.choice([Role.TARGET, Role.TARGET, Role.OTHER])
        if c.multi:
            door = rng.choice([Role.TARGET, Role.TARGET2, Role.OTHER])
        if c.relative:
            door = Role.OTHER
    return blocker, door


def _source_amount(d: Draft) -> int:
    """The first source's amount: a quantity pair's fuller one (the less full one's kept for the twin)."""
    if not d.combo.quantity:
        return 1600
    amount, d.low = _close_amounts(d.sc.rng)
    return amount


def _place_special(d: Draft) -> None:
    """The bowls in special places: the holder blocker sent up, the far source, the holder
    blocker pulled, the bowl in the door's sweep."""
    rng, sc, c = d.sc.rng, d.sc, d.combo
    if c.removal:
        kind = rng.choice(["topping", "tofu"])
        d.plan.removal = sc.add(sc.holder(), sc.pal.topping() if kind == "topping" else None, 1600, tofu=kind == "tofu")
    blocker_role, door_role = _draw_roles(d)
    if c.far:
        amount = _source_amount(d)
        d.src1 = d.plan.pull = sc.add(sc.far(), d.top1, amount)
    if blocker_role is not None:
        d.plan.pull = _place_role(d, sc.holder(), blocker_role)
    if door_role is not None:
        d.plan.door_pull = _place_role(d, sc.door(), door_role)


def _place_lookalikes(d: Draft) -> None:
    """The relative phrase's look-alikes: bowls of the first topping (source) or of tofu pudding
    (target), sometimes three in a row with two other bowls as the row's ends."""
    if d.rel_role is None:
        return
    rng, sc = d.sc.rng, d.sc

    def lookalike(xy) -> Bowl:
        return sc.add(xy, d.top1, 1600) if d.rel_role is Role.SOURCE else sc.add(xy, tofu=True)

    ncand = rng.choice([2, 3, 3])
    line = sc.line() if rng.random() < 0.5 else None
    if d.rel_role is Role.SOURCE and d.src1 is not None:
        d.cands.append(d.src1)
    if line:
        a, m, c = line
        for end in (a, c):
            sc.add(end, sc.pal.topping(), 1600) if rng.random() < 0.5 else sc.add(end)
        d.cands.append(lookalike(m))
    while len(d.cands) < ncand:
        d.cands.append(lookalike(sc.normal()))


def _place_orders(d: Draft) -> None:
    """The orders' bowls not placed yet: the first source (and its less full twin), the first
    target, the second order's source and target."""
    rng, sc = d.sc.rng, d.sc
    if d.src1 is None and d.rel_role is not Role.SOURCE:
        amount = _source_amount(d)
        d.src1 = sc.add(sc.normal(), d.top1, amount)
    if d.combo.quantity:
        d.twin = sc.add(sc.normal(), d.top1, d.low)
    if d.dst1 is None and d.rel_role is not Role.TARGET:  # a bowl sent up must be one the arm can lift
        d.dst1 = sc.add(sc.normal(min_radius=MIN_HANDLED_RADIUS + 0.005 if d.send else 0.0), tofu=rng.random() < 0.6)
    if d.combo.multi:
        d.src2 = sc.add(sc.normal(), sc.pal.topping(), rng.choice([1400, 1600]))
        if d.dst2 is None:  # a second bowl, or both toppings into the same one
            d.dst2 = sc.add(sc.normal(), tofu=rng.random() < 0.6) if rng.random() < 0.6 or d.dst1 is None else d.dst1


def _place_distractors(d: Draft) -> None:
    """Bowls no order uses, up to four or five bowls; never a look-alike of the phrase's bowls."""
    rng, sc = d.sc.rng, d.sc
    total = rng.choice([4, 5, 5])
    while len(sc.bowls) < total:
        try:
            xy = sc.distractor()
        except Reject:
            break
        if rng.random() < 0.5:
            sc.add(xy) if d.rel_role is Role.SOURCE else sc.add(xy, sc.pal.topping(), rng.choice([1200, 1600]))
        else:
            sc.add(xy, tofu=rng.random() < 0.5 and d.rel_role is not Role.TARGET)
    if len(sc.bowls) < 4:
        raise Reject("fewer than four bowls")


def _choose_phrase(d: Draft, layout: Layout) -> None:
    """The spatial phrase that names one look-alike (in the scene before and after the pulls),
    and that bowl as the first order's source or target."""
    if d.rel_role is None:
        return
    rng, sc, plan = d.sc.rng, d.sc, d.plan
    pos0 = {b.color: (b.x, b.y) for b in sc.bowls}
    after = dict(pos0)
    for p in (plan.door_pull, plan.pull):
        if p is not None:
            after[p.color] = layout.staging_xy
    names = [c.color for c in d.cands]
    anchors = [b.color for b in sc.bowls if b not in d.cands]
    found = phrases(_noun(d.cands[0]), names, anchors, [pos0, after], layout)
    if d.rel_role is Role.SOURCE and d.combo.far:
        found = [p for p in found if p.chosen == d.src1.color]
    elif d.rel_role is Role.SOURCE:
        found = [p for p in found if layout.reachable(S.SCOOP, *pos0[p.chosen])]
    else:
        found = [p for p in found if layout.reachable(S.DROP_FOOD, *pos0[p.chosen])]
    if not found:
        raise Reject("no clear spatial phrase")
    betweens = [p for p in found if " between " in p.text]
    if betweens and rng.random() < 0.7:  # the rarest kind of phrase, taken when the layout offers it
        found = betweens
    d.phrase = rng.choice(found)
    pick = next(b for b in sc.bowls if b.color == d.phrase.chosen)
    if d.rel_role is Role.SOURCE:
        d.src1 = pick
    else:
        d.dst1 = pick


def _count_orders(d: Draft) -> None:
    """The orders, up to three scoops each, and the bowl sent up at the end."""
    rng = d.sc.rng
    if d.combo.multi:
        n1, n2 = rng.choice([(1, 1), (1, 2), (2, 1), (2, 2), (1, 3), (3, 1)])
        d.plan.orders = [Order(d.src1, d.dst1, n1), Order(d.src2, d.dst2, n2)]
    else:
        d.plan.orders = [Order(d.src1, d.dst1, rng.choice([1, 1, 2, 2, 3]))]
    if d.send:
        d.plan.send = d.dst1


def compose(rng: random.Random, layout: Layout, tags: tuple[str, ...]):
    """One draft of a task combining ``tags``: (bowls, instruction, plan, wrong plans, orders, tags).

    The stages place the bowls in a fixed order (the random draws of a seed are those of every
    earlier version): special places first, then the phrase's look-alikes, the orders' bowls,
    the distractors; then the phrase, the counts and the words."""
    d = _start(rng, layout, tags)
    _place_special(d)
    _place_lookalikes(d)
    _place_orders(d)
    _place_distractors(d)
    _choose_phrase(d, layout)
    _count_orders(d)
    instruction = _words(rng, d.sc, d.plan, d.phrase, d.rel_role, d.combo.quantity)
    wrong = _mistakes(d.plan, d.want, d.twin, d.phrase, d.rel_role, d.sc)
    orders = {(o.src.color, o.dst.color, o.topping): o.n for o in d.plan.orders}
    return d.sc.bowls, instruction, d.plan.steps(), wrong, orders, tuple(c for c in CONSTRAINTS if c in d.want)


def _words(rng, sc: Scene, plan: Plan, phrase: Phrase | None, rel_role, quantity: bool) -> str:
    def src_words(o: Order, first: bool) -> str:
        if first and phrase is not None and rel_role == Role.SOURCE:
            return f"of {o.topping} from {phrase.text}"
        if first and quantity:
            return rng.choice([f"of {o.topping} from the fuller of the two bowls of {o.topping}",
                               f"of {o.topping} from whichever bowl of {o.topping} holds more",
                               f"of {o.topping} from the bowl with more {o.topping} in it"])
        return f"of {o.topping}"

    def dst_words(o: Order, first: bool) -> str:
        if first and phrase is not None and rel_role == Role.TARGET:
            return phrase.text
        return f"the {o.dst.color} bowl"

    amounts = [f"{_count(rng, o.n)} {src_words(o, i == 0)}" for i, o in enumerate(plan.orders)]
    clauses = [f"{a} into {dst_words(o, i == 0)}" for i, (a, o) in enumerate(zip(amounts, plan.orders))]
    if len(clauses) == 1:
        body = rng.choice(["Put {0}.", "Please put {0}.", "Could you put {0}?", "I'd like {0}, please."]).format(*clauses)
    elif plan.orders[0].dst is plan.orders[1].dst:  # two toppings into one bowl
        into = dst_words(plan.orders[0], True)
        body = rng.choice([f"Put {amounts[0]} and {amounts[1]} into {into}.",
                           f"Please put {amounts[0]} into {into}, and also {amounts[1]}.",
                           f"Two toppings for {into}: {amounts[0]} and {amounts[1]}."])
    else:
        body = rng.choice(["Put {0}, and {1}.", "Please put {0}; also put {1}.",
                           "Two orders: {0}, and {1}."]).format(*clauses)
    if plan.send is not None:
        if len(plan.orders) == 1:
            body = body.rstrip(".?,") + rng.choice([". Then send that bowl up in the dumbwaiter.",
                                                     ". Afterwards, put that bowl into the dumbwaiter and start it."])
        else:
            body = body.rstrip(".?,") + rng.choice([f". Then send the {plan.send.color} bowl up in the dumbwaiter.",
                                                     f". Afterwards, put the {plan.send.color} bowl into the dumbwaiter "
                                                     "and start it."])
    if plan.removal is not None:
        first = rng.choice([f"First send the {plan.removal.color} bowl up in the dumbwaiter; then ",
                            f"Start by sending the {plan.removal.color} bowl up in the dumbwaiter, then "])
        body = first + body[0].lower() + body[1:]
    return body


def _mistakes(plan: Plan, want: set, twin: Bowl | None, phrase: Phrase | None, rel_role, sc: Scene) -> list[list[str]]:
    out: list[list[str]] = []
    if "reach" in want:
        out.append(replace(plan, pull=None).steps())
    if "holder" in want:
        out.append(plan.steps(spoon_first=True) if plan.removal else replace(plan, pull=None).steps())
    if "door" in want:
        out.append(replace(plan, door_pull=None).steps())
    if "quantity" in want and twin is not None:
        o = plan.orders[0]
        out.append(replace(plan, orders=[Order(twin, o.dst, o.n)] + plan.orders[1:]).steps())
    if "relative" in want and phrase is not None:
        o = plan.orders[0]
        runner = next(b for b in sc.bowls if b.color == phrase.runner)
        swapped = Order(runner, o.dst, o.n) if rel_role == Role.SOURCE else Order(o.src, runner, o.n)
        send = runner if (plan.send is o.dst and rel_role == Role.TARGET) else plan.send
        out.append(replace(plan, orders=[swapped] + plan.orders[1:], send=send).steps())
    if len(plan.orders) > 1:
        for i in range(len(plan.orders)):
            out.append(replace(plan, orders=plan.orders[:i] + plan.orders[i + 1:]).steps())
        if plan.send is not None and plan.orders[1].dst is not plan.send:
            out.append(replace(plan, send=plan.orders[1].dst).steps())
    if plan.removal is not None:
        out.append(replace(plan, removal=None).steps())
    for i, o in enumerate(plan.orders):
        if o.n > 1:
            out.append(replace(plan, orders=plan.orders[:i] + [Order(o.src, o.dst, o.n - 1)] + plan.orders[i + 1:]).steps())
    return out


def generate_plus(seed: int = 0, per_category: int = 30, layout: Layout = DEFAULT_LAYOUT,
                  categories=tuple(Category), max_tries: int = 4000) -> list[Task]:
    """``per_category`` verified compositional tasks per category, the same for the same seed;
    the constraint sets of a category are drawn in turn, so that each appears equally often."""
    def make(rng, cat, made):
        combos = COMBOS[cat]
        combo = combos[made % len(combos)]
        bowls, instruction, answer, wrong, orders, tags = compose(rng, layout, combo)
        task = parse_task(f"{cat.key}/{made + 1}", cat, raw_task(bowls, instruction, answer),
                          source=f"generator:tier=plus:seed={seed}")
        task = replace(task, constraints=tags, knowledge=KNOWLEDGE)

        def check():
            verify(task, wrong, layout, orders=orders)
            got = posed(task, layout, goal_for(task, layout))
            if got != set(tags):
                raise Reject(f"tagged {sorted(tags)} but the scene poses {sorted(got)}")
            unfair = fairness_problem(task)
            if unfair:
                raise Reject(unfair)

        return task, signature(instruction, bowls), check

    return draw_tasks("quarc-plus", seed, per_category, categories, max_tries, make)
