"""Whether a task can be decided from what the planner is given: the checks of ``quarc tasks
check`` and of the generators (issue 26).

- ``quantity``: an instruction that names a bowl by its amount ("the fuller bowl", "whichever
  bowl holds more", "as many as you can in one scoop", "the one with only a few") is fair only
  when the difference shows in the observation image. The MuJoCo world measures what the camera
  sees of each bowl's food (``MujocoWorld.visible_food``, found through the worlds registry: this
  layer never imports the simulator); the named bowl's *fill* (the share of its visible inside
  that food covers) must beat every rival's by :data:`FILL_MARGIN`, at the run's image size.
- ``viewpoint``: no "left" or "right" whose owner is left open ("the bowl furthest to your left":
  the camera faces the robot, so the image's left is the robot's right), and no place named from
  "you" ("the bowl closest to you": the robot, or the one looking at the image?). "the robot's
  left", "(from the robot's side)" and "closest to the robot" say whose.
- ``facts``: what a careful planner needs and the image cannot show is stated in the task's
  knowledge (:data:`FACTS`, the suite file's ``knowledge``): the one staging spot for a task whose
  reference pulls a bowl there, where the opened door lies for a task that opens it, where the
  camera stands for a task that says "the robot's left".

Reading a task never needs MuJoCo: only :func:`quantity_problem` builds a world.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from quarc.tasks import skills as S
from quarc.tasks.model import Task
from quarc.world.worlds import make_world

#: The named bowl's fill must exceed every rival's by this much (docs/WORLD.md, "What the camera
#: shows of an amount": at 1920x1080 a full bowl's fill is 0.89-0.93 whether it holds 1300 or
#: 1600 balls, 800 balls give 0.80, 600 0.71, 400 0.47, 200 0.24).
FILL_MARGIN = 0.25
#: A bowl whose inside shows fewer pixels than this cannot be judged at all.
MIN_SEEN_PIXELS = 150
#: The image size of a run by default (the paper's camera).
DEFAULT_SIZE = (1920, 1080)

MORE = re.compile(r"\b(fuller|fullest|more|most|as many|as much)\b", re.IGNORECASE)
LESS = re.compile(r"\b(only a few|fewer|fewest|less|least|emptier|emptiest|almost empty|nearly empty)\b",
                  re.IGNORECASE)
_SIDE = re.compile(r"\b(left|right)(most)?\b", re.IGNORECASE)
_YOU = re.compile(r"\b(closest|nearest|furthest|farthest|next|close|near|far)( to| from)? you\b", re.IGNORECASE)
_OWNED = re.compile(r"\bthe robot's (left|right)\b|\b(left|right)most [a-z ]{0,30}\(from the robot's side\)",
                    re.IGNORECASE)

#: The facts a suite's knowledge may state (``"knowledge": {"staging": "...", ...}`` in a suite file).
FACTS = ("staging", "door", "camera")

#: What the built-in suites state for the planner (their files' ``knowledge``; the geometry is
#: :mod:`quarc.world.layout`'s: staging spot (0.58, 0.01), holder (0.41, -0.36), dumbwaiter at
#: +y, its 0.30 m door hinged at (0.65, 0.47), swinging from along the cabinet's front to across
#: the table).
SCENE_FACTS = {
    "staging": ("pull_bowl_closer puts a bowl on the one staging spot, in the middle of the table. The spot holds "
                "one bowl: while a bowl stands there no other bowl can be pulled, and no skill moves a bowl off it "
                "again except putting it into the dumbwaiter."),
    "door": ("The dumbwaiter door is hinged at the dumbwaiter's corner farthest from the robot. Opened, it stands "
             "out from there across the table towards the middle (30 cm), and on its way it sweeps the quarter circle "
             "in front of the dumbwaiter: a bowl standing there must be pulled to the middle before the door is "
             "opened. It stays open there until it is closed."),
    "camera": ("The camera looks at the robot from the far side of the table: the image's left is the robot's right. "
               "The tool holder stands at the robot's right, the dumbwaiter at its left."),
}


@dataclass(frozen=True)
class AmountReference:
    """A bowl the instruction names by its amount: ``named`` (a colour), ``more`` (True: the
    fuller, False: the less full), ``rivals``: the other bowls the words leave as candidates."""

    named: str
    more: bool
    rivals: tuple[str, ...]


def _scoop_sources(task: Task) -> list[str]:
    out: list[str] = []
    at = None
    for s in task.answer:
        at = S.move_target(s) or at
        if s == S.SCOOP and at and at not in out:
            out.append(at)
    return out


def _amt(b, top: str) -> int:
    return sum(t.amount for t in b.toppings if t.name == top)


def amount_references(task: Task) -> list[AmountReference]:
    """The bowls ``task``'s instruction names by their amount (none for most tasks): each bowl
    the reference scoops from, when the words compare amounts and other bowls of its food (the
    same topping; the same kind, "beans", when the words name only the kind; any food when they
    name none) hold less (or, for "only a few", more)."""
    text = task.instruction
    more, less = bool(MORE.search(text)), bool(LESS.search(text))
    if not (more or less):
        return []
    low = text.lower()
    balls = [b for b in task.bowls if not b.tofu and b.amount > 0]
    out = []
    for src in _scoop_sources(task):
        b = task.bowl(src)
        if b is None or b.tofu or not b.toppings:
            continue
        top = b.toppings[0].name
        same = [o for o in balls if o is not b and _amt(o, top) > 0]
        if not same:
            kind = top.split()[-1]
            if top in low:
                continue  # the only bowl of a food the words name
            if kind in low:
                same = [o for o in balls if o is not b and any(t.name.split()[-1] == kind for t in o.toppings)]
            else:
                same = [o for o in balls if o is not b]
        if not same:
            continue
        mine = _amt(b, top) if any(_amt(o, top) for o in same) else b.amount
        theirs = [_amt(o, top) if _amt(o, top) else o.amount for o in same]
        if more and mine > max(theirs):
            out.append(AmountReference(src, True, tuple(o.color for o in same)))
        elif less and mine < min(theirs):
            out.append(AmountReference(src, False, tuple(o.color for o in same)))
    return out


def visible_fills(task: Task, size: tuple[int, int] = DEFAULT_SIZE, world: str = "mujoco") -> dict[str, dict]:
    """Per bowl colour, what ``world`` (by name) shows of its food in the first image at ``size``."""
    w = make_world(world, task, width=size[0], height=size[1])
    try:
        return w.visible_food(*size)
    finally:
        w.close()


def fill_problem(refs: list[AmountReference], fills: dict[str, dict], size: tuple[int, int]) -> str | None:
    """The first reference of ``refs`` whose named bowl does not stand out by :data:`FILL_MARGIN`."""
    where = f"at {size[0]}x{size[1]}"
    for r in refs:
        seen = {c: fills[c] for c in (r.named,) + r.rivals}
        for c, f in seen.items():
            if f["food"] + f["floor"] < MIN_SEEN_PIXELS:
                return f"the inside of the {c} bowl shows only {f['food'] + f['floor']} pixels {where}"
        mine = seen[r.named]["fill"]
        for c in r.rivals:
            theirs = seen[c]["fill"]
            gap = (mine - theirs) if r.more else (theirs - mine)
            if gap < FILL_MARGIN:
                word = "fuller" if r.more else "less full"
                return (f"the {r.named} bowl is named as the {word} one, but {where} its food covers {mine:.2f} of "
                        f"its visible inside and the {c} bowl's {theirs:.2f} (a difference under {FILL_MARGIN})")
    return None


def quantity_problem(task: Task, size: tuple[int, int] = DEFAULT_SIZE, world: str = "mujoco") -> str | None:
    """Why the amounts ``task`` names a bowl by do not show in its first image at ``size``, or
    None (also for a task that names no bowl by its amount). Builds the MuJoCo world (found by
    name) only for a task that does."""
    refs = amount_references(task)
    if not refs:
        return None
    return fill_problem(refs, visible_fills(task, size, world), size)


def viewpoint_problem(task: Task) -> str | None:
    """Why ``task``'s instruction leaves open whose left or right, or whose place, it means; or None."""
    rest = _OWNED.sub("", task.instruction)
    m = _SIDE.search(rest)
    if m:
        return (f"the instruction says {m.group(0)!r} without saying whose: the camera faces the robot, so the "
                "image's left is the robot's right (say \"the robot's left\")")
    m = _YOU.search(task.instruction)
    if m:
        return (f"the instruction says {m.group(0)!r}: the robot, or whoever looks at the image from the camera? "
                "(say \"the robot\")")
    return None


def needed_facts(task: Task) -> list[str]:
    """The facts of :data:`FACTS` a planner needs for ``task`` and cannot see in the image."""
    out = []
    if S.PULL_BOWL_CLOSER in task.answer:
        out.append("staging")
    if S.OPEN_DUMBWAITER in task.answer:
        out.append("door")
    if _OWNED.search(task.instruction):
        out.append("camera")
    return out


_FACT_WORDS = {
    "staging": "that the table has one staging spot for a pulled bowl",
    "door": "where the opened dumbwaiter door lies",
    "camera": "where the camera stands (whose left the image shows)",
}


def facts_problem(task: Task) -> str | None:
    """Which needed fact ``task``'s knowledge does not state, or None."""
    stated = {k for k, _ in task.knowledge}
    missing = [f for f in needed_facts(task) if f not in stated]
    if missing:
        return "the planner is not told " + " nor ".join(_FACT_WORDS[f] for f in missing)
    return None


#: The checks of ``quarc tasks check``, in report order: name -> function(task) -> reason or None.
#: ``quantity`` needs the MuJoCo world (and takes the image size); the others read the task only.
CHECKS = {"quantity": quantity_problem, "viewpoint": viewpoint_problem, "facts": facts_problem}


def fairness_problem(task: Task, size: tuple[int, int] = DEFAULT_SIZE) -> str | None:
    """The first check of :data:`CHECKS` that ``task`` fails, as ``"check: reason"``, or None
    (the generators' test; the image check last, as it renders)."""
    for name in ("viewpoint", "facts", "quantity"):
        fn = CHECKS[name]
        why = fn(task, size) if name == "quantity" else fn(task)
        if why:
            return f"{name}: {why}"
    return None
