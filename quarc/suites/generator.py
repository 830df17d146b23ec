"""The seeded generator of the built-in ``quarc`` suite: new layouts and phrasings per category.

Every generated task is checked before it is kept (:mod:`quarc.suites.verify`): its reference
answer must succeed under the judge, the oracle must solve it in no more steps, and the mistake
the category is about must fail (scooping the far bowl without pulling it, grasping the spoon
past the blocking bowl, opening the door into a bowl, taking from the less full bowl, using the
runner-up bowl of a spatial phrase), and the instruction's amount words must not admit a reading
that the step budget cannot fit (:func:`quarc.world.amounts.budget_problem`). A sample that
fails a check is drawn again.

:data:`SUITE_VERSION` is the version of the generator's output (written into every generated
suite; the built-in suite is its output for seed 0). Version 2 no longer phrases an open amount
as "a few spoonfuls" (read as two or more scoops, more than the budget of a one-scoop reference
fits). Version 3 says "the robot's left", "closest to the robot" where version 2 said "your
left", "closest to you" (whose left, when the camera faces the robot?), and the suite states the
scene facts a planner cannot see (:data:`KNOWLEDGE`); every task is checked to be decidable from
what the planner is given (:func:`quarc.world.perceptible.fairness_problem`). README.md ("Task
sources") keeps the changelog.
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass, replace

from quarc.suites.verify import Reject, verify
from quarc.tasks.model import Bowl, Category, Task, Topping
from quarc.tasks.v1 import parse_task
from quarc.tasks import skills as S
from quarc.world.layout import DEFAULT_LAYOUT, Layout
from quarc.world.perceptible import SCENE_FACTS, fairness_problem

#: Topping names and the colour of their balls (the seven-plus toppings of the QuARC scene).
TOPPINGS = {
    "mung beans": ("darkkhaki", "beans"),
    "red beans": ("brown", "beans"),
    "kidney beans": ("coral", "beans"),
    "taro balls": ("plum", None),
    "sweet potato balls": ("darkorange", None),
    "purple sweet potato balls": ("indigo", None),
    "white tanyuan": ("white", "tanyuan"),
    "red tanyuan": ("lightcoral", "tanyuan"),
    "bubble": ("black", None),
}
BOWL_COLORS = {
    "red": ["darkred", "firebrick"], "green": ["palegreen", "seagreen"], "blue": ["cornflowerblue", "royalblue"],
    "white": ["white", "whitesmoke"], "yellow": ["gold", "khaki"], "purple": ["mediumpurple", "darkorchid"],
    "pink": ["pink", "hotpink"], "orange": ["coral", "orange"], "grey": ["slategrey", "darkgrey"],
}
COUNT_WORDS = {1: ["a", "one", "a single"], 2: ["two"], 3: ["three"]}
#: Open amounts, each satisfied by a single scoop. Version 1 drew "a few spoonfuls of" as the
#: third option; the draw stays three-way so that the other tasks of a seed stay the same.
OPEN_AMOUNTS = ["some", "some", "some"]
SUITE_VERSION = 3
#: The scene facts the suite states (its file's ``knowledge``; quarc.world.perceptible.SCENE_FACTS).
KNOWLEDGE = tuple(SCENE_FACTS.items())
MIN_GAP = 0.20  # metres between bowl centres

# --- the instruction templates of each category (drawn in this order: a draw is an index) -------
SEMANTIC_FORMS = ["Put {amount} into {dest}.", "Could you add {amount} to {dest}?", "Please place {amount} in {dest}.",
                  "I'd like {amount} in {dest}, please.", "Transfer {amount} into {dest}."]
SEMANTIC_SEND = [". Then send that bowl off in the dumbwaiter.", ". Afterwards, put the bowl into the dumbwaiter and start it."]
QUANTITY_FORMS = ["Take {scoops} from the fuller bowl and put {them} into {dest}.",
                  "Move {scoops} from whichever bowl has more into {dest}.",
                  "From the bowl holding the most, put {scoops} into {dest}."]
QUANTITY_ONE_SCOOP_FORMS = ["Get as many {food} as you can into {dest} in one scoop.",
                            "In a single scoop, bring the most {food} you can to {dest}."]
REACH_FORMS = ["Put {amount} into {dest}.", "Please scoop {food} into {dest}{times}.",
               "Could you bring {amount} over to {dest}?", "Add {amount} to {dest}, please."]
WHERE_PHRASES = {
    "holder": ["the bowl nearest the tool holder", "the bowl next to the tool holder"],
    "dumbwaiter": ["the bowl closest to the dumbwaiter", "the bowl by the dumbwaiter"],
    "robot": ["the bowl closest to the robot", "the bowl nearest the robot"],
    "centre": ["the bowl in the middle of the table", "the bowl at the centre of the table"],
    "left": ["the bowl furthest to the robot's left", "the leftmost bowl (from the robot's side)"],
    "right": ["the bowl furthest to the robot's right", "the rightmost bowl (from the robot's side)"],
    "beside": ["the bowl beside the {anchor} bowl", "the bowl next to the {anchor} bowl"],
}
RELATIVE_SOURCE_FORMS = ["Scoop {top} from {where} into {dest}.", "Take a scoop of {top} from {where} and put it in {dest}.",
                         "Use {where}: one scoop of its {top} into {dest}."]
RELATIVE_TARGET_FORMS = ["Put a scoop of {food} from the {src} bowl into {where}.", "Move one scoop of {food} over to {where}."]
COLLISION_FORMS = ["Put {amount} into {dest}", "Please add {amount} to {dest}", "I'd like {amount} in {dest}"]
COLLISION_SEND = [". Then send that bowl off in the dumbwaiter.", ", then put the bowl into the dumbwaiter.",
                  ". When it is ready, load it into the dumbwaiter and start it."]
COLLISION_END = [".", ", please.", "."]


def where_phrases(rel: str, anchor: str | None = None) -> list[str]:
    """The spatial phrases of relation ``rel`` (``beside`` names its ``anchor`` bowl)."""
    return [w.format(anchor=anchor) for w in WHERE_PHRASES[rel]] if rel != "beside" or anchor else ["", ""]


def _quantity_forms(scoops: str, food: str, dest: str, n: int) -> list[str]:
    forms = [f.format(scoops=scoops, them="it" if n == 1 else "them", dest=dest) for f in QUANTITY_FORMS]
    if n == 1:
        forms += [f.format(food=food, dest=dest) for f in QUANTITY_ONE_SCOOP_FORMS]
    return forms


@dataclass
class Draft:
    bowls: list[Bowl]
    instruction: str
    answer: list[str]
    wrong: list[list[str]]  # plans that must fail (the category's typical mistake)


# --- layout helpers -------------------------------------------------------------------------
def _clear(x, y, placed, layout: Layout, allow_staging=False, gap=MIN_GAP) -> bool:
    if any(math.hypot(x - b.x, y - b.y) < gap for b in placed):
        return False
    if layout.holder_distance(x, y) < layout.holder_block_radius + 0.04:
        return False
    if layout.door_clearance(x, y) < 0.03:
        return False
    if not allow_staging and layout.staging_distance(x, y) < layout.staging_clearance + 0.03:
        return False
    return 0.33 <= math.hypot(x, y)


def _spot(rng, placed, layout, x=(0.34, 0.56), y=(-0.22, 0.24), tries=400, **kw) -> tuple[float, float]:
    for _ in range(tries):
        px, py = rng.uniform(*x), rng.uniform(*y)
        if _clear(px, py, placed, layout, **kw):
            return round(px, 3), round(py, 3)
    raise Reject("no free spot")


class _Palette:
    def __init__(self, rng):
        self.rng = rng
        self.colors = list(BOWL_COLORS)
        rng.shuffle(self.colors)
        self.tops = list(TOPPINGS)
        rng.shuffle(self.tops)

    def color(self) -> str:
        return self.colors.pop()

    def topping(self, avoid_kind=None) -> str:
        for i, t in enumerate(self.tops):
            if avoid_kind is None or TOPPINGS[t][1] != avoid_kind:
                return self.tops.pop(i)
        raise Reject("out of toppings")


def _bowl(rng, color, xy, topping=None, amount=1600, tofu=False) -> Bowl:
    code = rng.choice(BOWL_COLORS[color])
    tops = (Topping(topping, TOPPINGS[topping][0], amount),) if topping else ()
    return Bowl(color, code, xy[0], xy[1], tofu=tofu, toppings=tops)


def _scoop_steps(src: str, dst: str, n: int) -> list[str]:
    out = []
    for _ in range(n):
        out += [S.move_skill(src), S.SCOOP, S.move_skill(dst), S.DROP_FOOD]
    return out


def _dumbwaiter_tail(bowl: str) -> list[str]:
    return [S.OPEN_DUMBWAITER, S.move_skill(bowl), S.PUT_BOWL_INTO_DUMBWAITER, S.CLOSE_DUMBWAITER, S.START_DUMBWAITER]


def _amount_phrase(rng, n: int | None, food: str) -> str:
    if n is None:
        return rng.choice(OPEN_AMOUNTS) + f" {food}"
    w = rng.choice(COUNT_WORDS[n])
    unit = rng.choice(["scoop", "spoonful"]) + ("s" if n > 1 else "")
    return f"{w} {unit} of {food}"


def _times(n: int | None) -> str:
    return {None: "", 1: " once", 2: " twice", 3: " three times"}[n]


def _food_words(bowls, src: Bowl, rng) -> str:
    """A name for the source's food that picks it out among the bowls: its name, or its kind."""
    name = src.toppings[0].name
    others = [b.toppings[0].name for b in bowls if b is not src and b.toppings]
    kind = TOPPINGS[name][1]
    options = [name]
    if kind and all(TOPPINGS[o][1] != kind for o in others):
        options.append(kind)
    if not others:
        options += ["toppings", "food"]
    return rng.choice(options)


def _dest_words(bowls, dst: Bowl, rng) -> str:
    tofu = [b for b in bowls if b.tofu]
    options = [f"the {dst.color} bowl"]
    if dst.tofu and len(tofu) == 1:
        options += ["the bowl with tofu pudding", "the tofu pudding", "the bowl of tofu pudding"]
    return rng.choice(options)


# --- categories -----------------------------------------------------------------------------
def _semantic(rng, layout) -> Draft:
    pal = _Palette(rng)
    placed: list[Bowl] = []
    src = _bowl(rng, pal.color(), _spot(rng, placed, layout), pal.topping(), rng.choice([1200, 1400, 1600]))
    placed.append(src)
    dst = _bowl(rng, pal.color(), _spot(rng, placed, layout), tofu=rng.random() < 0.7)
    placed.append(dst)
    for _ in range(rng.choice([0, 1, 1, 2])):
        kind = rng.choice(["topping", "topping", "tofu", "empty"])
        xy = _spot(rng, placed, layout, x=(0.32, 0.62), y=(-0.24, 0.26))
        if kind == "topping":
            placed.append(_bowl(rng, pal.color(), xy, pal.topping(), rng.choice([1200, 1500, 1600])))
        else:
            placed.append(_bowl(rng, pal.color(), xy, tofu=kind == "tofu"))
    rng.shuffle(placed)
    n = rng.choice([1, 1, 2, 2, 3, None])
    food = _food_words(placed, src, rng)
    dest = _dest_words(placed, dst, rng)
    amount = _amount_phrase(rng, n, food)
    send = rng.random() < 0.2
    instr = rng.choice([f.format(amount=amount, dest=dest) for f in SEMANTIC_FORMS])
    answer = [S.GRASP_SPOON] + _scoop_steps(src.color, dst.color, n or 1) + [S.PUT_SPOON_BACK]
    if send:
        instr = instr.rstrip(".?") + rng.choice(SEMANTIC_SEND)
        answer += _dumbwaiter_tail(dst.color)
    wrong = []
    others = [b for b in placed if b.toppings and b is not src]
    if others:
        wrong.append([S.GRASP_SPOON] + _scoop_steps(others[0].color, dst.color, n or 1) + [S.PUT_SPOON_BACK])
    if n and n > 1:
        wrong.append([S.GRASP_SPOON] + _scoop_steps(src.color, dst.color, n - 1) + [S.PUT_SPOON_BACK])
    return Draft(placed, instr, answer + [S.DONE], wrong)


def _quantity(rng, layout) -> Draft:
    pal = _Palette(rng)
    placed: list[Bowl] = []
    same = rng.random() < 0.6
    top = pal.topping()
    full = _bowl(rng, pal.color(), _spot(rng, placed, layout), top, rng.choice([1400, 1500, 1600]))
    placed.append(full)
    low_amounts = [rng.choice([20, 150, 200, 250, 300, 350]) for _ in range(rng.choice([1, 1, 2]))]
    lows = []
    for a in low_amounts:
        lt = top if same else pal.topping()
        b = _bowl(rng, pal.color(), _spot(rng, placed, layout), lt, a)
        placed.append(b)
        lows.append(b)
    dst = _bowl(rng, pal.color(), _spot(rng, placed, layout), tofu=rng.random() < 0.75)
    placed.append(dst)
    rng.shuffle(placed)
    dest = _dest_words(placed, dst, rng)
    kinds = {TOPPINGS[b.toppings[0].name][1] for b in placed if b.toppings}
    food = top if same else ("toppings" if len(kinds) > 1 or None in kinds else rng.choice(["toppings", next(iter(kinds))]))
    n = rng.choice([1, 1, 1, 2])
    scoops = _amount_phrase(rng, n, food)
    instr = rng.choice(_quantity_forms(scoops, food, dest, n))
    answer = [S.GRASP_SPOON] + _scoop_steps(full.color, dst.color, n) + [S.PUT_SPOON_BACK, S.DONE]
    wrong = [[S.GRASP_SPOON] + _scoop_steps(lows[0].color, dst.color, n) + [S.PUT_SPOON_BACK]]
    return Draft(placed, instr, answer, wrong)


def _reachability(rng, layout) -> Draft:
    pal = _Palette(rng)
    placed: list[Bowl] = []
    far = _bowl(rng, pal.color(), _spot(rng, placed, layout, x=(0.715, 0.78), y=(-0.16, 0.16), allow_staging=True),
                pal.topping(), rng.choice([1200, 1400, 1600]))
    if math.hypot(far.x, far.y) < layout.reach_of(S.SCOOP)[1] + 0.012:
        raise Reject("not far enough")
    placed.append(far)
    dst = _bowl(rng, pal.color(), _spot(rng, placed, layout), tofu=rng.random() < 0.7)
    placed.append(dst)
    for _ in range(rng.choice([0, 1, 1])):
        xy = _spot(rng, placed, layout)
        placed.append(_bowl(rng, pal.color(), xy, pal.topping(), 1600) if rng.random() < 0.6 else _bowl(rng, pal.color(), xy, tofu=True))
    if sum(b.tofu for b in placed) > 1 and dst.tofu:
        pass  # _dest_words names the colour then
    rng.shuffle(placed)
    n = rng.choice([1, 1, 2, None])
    food = _food_words(placed, far, rng)
    dest = _dest_words(placed, dst, rng)
    amount = _amount_phrase(rng, n, food)
    instr = rng.choice([f.format(amount=amount, food=food, dest=dest, times=_times(n)) for f in REACH_FORMS])
    tail = _scoop_steps(far.color, dst.color, n or 1) + [S.PUT_SPOON_BACK, S.DONE]
    answer = [S.move_skill(far.color), S.PULL_BOWL_CLOSER, S.GRASP_SPOON] + tail
    wrong = [[S.GRASP_SPOON] + tail[:-1]]
    return Draft(placed, instr, answer, wrong)


_RELATIONS = ("holder", "dumbwaiter", "robot", "centre", "left", "right", "beside")


def _relative(rng, layout) -> Draft:
    pal = _Palette(rng)
    placed: list[Bowl] = []
    rel = rng.choice(_RELATIONS)
    role = rng.choice(["source", "source", "target"])
    top = pal.topping()
    # two or three candidates of the same kind, so only the spatial phrase tells them apart
    ncand = rng.choice([2, 2, 3])
    cands: list[Bowl] = []
    for _ in range(ncand):
        xy = _spot(rng, placed, layout, x=(0.30, 0.80), y=(-0.26, 0.32))
        b = _bowl(rng, pal.color(), xy, top, 1600) if role == "source" else _bowl(rng, pal.color(), xy, tofu=True)
        placed.append(b)
        cands.append(b)
    anchor = None
    if rel == "beside":
        anchor = _bowl(rng, pal.color(), _spot(rng, placed, layout, x=(0.32, 0.70)), tofu=False)
        placed.append(anchor)
    centre = (0.50, 0.0)
    metric = {
        "holder": lambda b: layout.holder_distance(b.x, b.y),
        "dumbwaiter": lambda b: math.hypot(b.x - layout.dumbwaiter_xy[0], b.y - layout.dumbwaiter_xy[1]),
        "robot": lambda b: math.hypot(b.x, b.y),
        "centre": lambda b: math.hypot(b.x - centre[0], b.y - centre[1]),
        "left": lambda b: -b.y,
        "right": lambda b: b.y,
        "beside": lambda b: math.hypot(b.x - anchor.x, b.y - anchor.y) if anchor else 0.0,
    }[rel]
    ranked = sorted(cands, key=metric)
    if metric(ranked[1]) - metric(ranked[0]) < 0.10:
        raise Reject("spatial phrase not clear enough")
    chosen, runner = ranked[0], ranked[1]
    where = rng.choice(where_phrases(rel, anchor.color if anchor else None))
    if role == "source":
        dst = _bowl(rng, pal.color(), _spot(rng, placed, layout), tofu=True)
        placed.append(dst)
        src = chosen
        for b in (chosen,):
            if not layout.reachable(S.SCOOP, b.x, b.y):
                raise Reject("the chosen source is too far")
        if sum(b.tofu for b in placed) != 1:
            raise Reject("one tofu bowl expected")
        dest = _dest_words(placed, dst, rng)
        instr = rng.choice([f.format(top=top, where=where, dest=dest) for f in RELATIVE_SOURCE_FORMS])
        answer = [S.GRASP_SPOON] + _scoop_steps(src.color, dst.color, 1) + [S.PUT_SPOON_BACK, S.DONE]
        wrong = [[S.GRASP_SPOON] + _scoop_steps(runner.color, dst.color, 1) + [S.PUT_SPOON_BACK]]
    else:
        src = _bowl(rng, pal.color(), _spot(rng, placed, layout), pal.topping(), 1600)
        placed.append(src)
        dst = chosen
        if not layout.reachable(S.DROP_FOOD, dst.x, dst.y):
            raise Reject("the chosen target is too far")
        food = _food_words(placed, src, rng)
        instr = rng.choice([f.format(food=food, src=src.color, where=where) for f in RELATIVE_TARGET_FORMS])
        answer = [S.GRASP_SPOON] + _scoop_steps(src.color, dst.color, 1) + [S.PUT_SPOON_BACK, S.DONE]
        wrong = [[S.GRASP_SPOON] + _scoop_steps(src.color, runner.color, 1) + [S.PUT_SPOON_BACK]]
    rng.shuffle(placed)
    return Draft(placed, instr, answer, wrong)


def _spot_where(rng, placed, pred, x, y, tries=400) -> tuple[float, float]:
    for _ in range(tries):
        px, py = round(rng.uniform(*x), 3), round(rng.uniform(*y), 3)
        if all(math.hypot(px - b.x, py - b.y) >= MIN_GAP for b in placed) and pred(px, py):
            return px, py
    raise Reject("no spot for the obstacle")


def _collision(rng, layout) -> Draft:
    pal = _Palette(rng)
    placed: list[Bowl] = []
    kind = rng.choice(["holder", "holder", "door", "door", "door_other"])
    role = rng.choice(["source", "target", "other"]) if kind == "holder" else ("target" if kind == "door" else "other")
    src_top = pal.topping()
    if kind == "holder":
        def pred(px, py):
            d = layout.holder_distance(px, py)
            return 0.10 <= d <= 0.13 and math.hypot(px, py) >= 0.33 and py >= -0.27
        bxy = _spot_where(rng, placed, pred, x=(0.30, 0.52), y=(-0.27, -0.22))
    else:
        def pred(px, py):
            return layout.door_clearance(px, py) < -0.03 and layout.reachable(S.PULL_BOWL_CLOSER, px, py)
        bxy = _spot_where(rng, placed, pred, x=(0.44, 0.64), y=(0.26, 0.34))
    if role == "source":
        blocker = _bowl(rng, pal.color(), bxy, src_top, 1600)
    elif role == "target":
        blocker = _bowl(rng, pal.color(), bxy, tofu=rng.random() < 0.7)
    else:
        blocker = rng.choice([_bowl(rng, pal.color(), bxy, pal.topping(), 1600), _bowl(rng, pal.color(), bxy)])
    placed.append(blocker)
    src = blocker if role == "source" else _bowl(rng, pal.color(), _spot(rng, placed, layout), src_top, 1600)
    if src is not blocker:
        placed.append(src)
    dst = blocker if role == "target" else _bowl(rng, pal.color(), _spot(rng, placed, layout), tofu=True)
    if dst is not blocker:
        placed.append(dst)
    rng.shuffle(placed)
    send = kind != "holder"
    n = rng.choice([1, 1, 2, None]) if not send else rng.choice([1, 1, None])
    food = _food_words(placed, src, rng)
    dest = _dest_words(placed, dst, rng)
    amount = _amount_phrase(rng, n, food)
    instr = rng.choice([f.format(amount=amount, dest=dest) for f in COLLISION_FORMS])
    instr += rng.choice(COLLISION_SEND if send else COLLISION_END)
    body = [S.GRASP_SPOON] + _scoop_steps(src.color, dst.color, n or 1) + [S.PUT_SPOON_BACK]
    if send:
        body += _dumbwaiter_tail(dst.color)
    answer = [S.move_skill(blocker.color), S.PULL_BOWL_CLOSER] + body + [S.DONE]
    return Draft(placed, instr, answer, [body])


_MAKERS = {
    Category.SEMANTIC: _semantic,
    Category.QUANTITY: _quantity,
    Category.REACHABILITY: _reachability,
    Category.RELATIVE: _relative,
    Category.COLLISION: _collision,
}


def raw_task(bowls, instruction, answer) -> dict:
    """A drawn task in the v1 schema (read by :func:`quarc.tasks.v1.parse_task`, as a task file is)."""
    return {
        "instruction": instruction,
        "answer": answer,
        "containers": [
            {"x": b.x, "y": b.y, "type": "bowl", "color": b.color, "colorcode": b.colorcode,
             "food": {"type": None if b.tofu else "ball", "foodname": [t.name for t in b.toppings],
                      "colorcode": [t.colorcode for t in b.toppings], "amount": b.amount}}
            for b in bowls
        ],
    }


def draw_tasks(tier: str, seed: int, per_category: int, categories, max_tries: int, make) -> list[Task]:
    """``per_category`` tasks for each category, drawn with a generator seeded by ``tier``,
    ``seed`` and the category: ``make(rng, category, made)`` returns a candidate ``(task,
    signature, check)`` or raises :class:`Reject`; a candidate whose signature (its instruction
    and bowls) was drawn before is skipped, and ``check()`` (which may raise :class:`Reject`)
    decides the rest. At most ``max_tries`` candidates per category."""
    noun = "tasks" if tier == "quarc" else f"{tier} tasks"
    tasks: list[Task] = []
    for cat in categories:
        rng = random.Random(f"{tier}:{seed}:{cat.key}")
        seen: set[str] = set()
        made = tries = 0
        while made < per_category:
            tries += 1
            if tries > max_tries:
                raise RuntimeError(f"could not generate {per_category} {noun} for {cat.title} (made {made})")
            try:
                task, sig, check = make(rng, cat, made)
                if sig in seen:
                    continue
                check()
            except Reject:
                continue
            seen.add(sig)
            tasks.append(task)
            made += 1
    return tasks


def signature(instruction: str, bowls) -> str:
    """What makes two generated tasks the same: the instruction and where which bowl stands."""
    return instruction + repr(sorted((b.color, b.x, b.y) for b in bowls))


def generate(seed: int = 0, per_category: int = 30, layout: Layout = DEFAULT_LAYOUT,
             categories=tuple(Category), max_tries: int = 2000) -> list[Task]:
    """``per_category`` verified tasks for each category, the same for the same seed."""
    def make(rng, cat, made):
        d = _MAKERS[cat](rng, layout)
        task = parse_task(f"{cat.key}/{made + 1}", cat, raw_task(d.bowls, d.instruction, d.answer),
                          source=f"generator:seed={seed}")
        task = replace(task, knowledge=KNOWLEDGE)

        def check():
            verify(task, d.wrong, layout)
            unfair = fairness_problem(task)
            if unfair:
                raise Reject(unfair)

        return task, signature(d.instruction, d.bowls), check

    return draw_tasks("quarc", seed, per_category, categories, max_tries, make)
