"""Reader for the original QuARC task files (``category_key -> index -> task``, YAML).

Every task is first checked against the v1 schema (:class:`quarc.tasks.schema.V1Task`: unknown
keys, wrong types, NaN, bowls off the table and amounts out of range make the task invalid with
the reason). Every quirk of the published files is then handled here and reported as a note on
the task: placeholder ``empty`` steps are dropped, ``gray`` is read as ``grey``, colour typos
within two edits of a known colour (containers) or of a colour on the table (answers) are
repaired, answers that end without ``DONE`` get one, and tofu bowls that still list toppings
keep only their tofu. A task that stays inconsistent (its answer names a bowl that is not on the
table) is returned as an :class:`~quarc.tasks.model.InvalidTask` with the reason; reading goes
on with the rest.
"""

from __future__ import annotations

import math
import random
from collections.abc import Mapping

from pydantic import ValidationError

from quarc.errors import TaskFormatError
from quarc.strict import did_you_mean, one_line
from quarc.tasks.colors import DEFAULT_COLORCODES, normalise_container_color
from quarc.tasks.limits import BOWL_RADIUS, MAX_ID, MIN_BOWL_GAP, num, overlap
from quarc.tasks.model import Bowl, Category, InvalidTask, Task, Topping
from quarc.tasks.schema import V1Task
from quarc.tasks.skills import DONE, PLACEHOLDER, normalise_skill

_TOFU_TYPES = {None, "none", "null", "tofu", "tofu pudding", "tofu_pudding"}
_BALL_TYPES = ("ball", "balls", "topping", "toppings")


def parse_document(doc, source: str, seed: int = 0) -> tuple[list[Task], list[InvalidTask]]:
    """Read one parsed YAML document of the v1 schema."""
    if not isinstance(doc, Mapping):
        raise TaskFormatError(f"{source}: expected a mapping of category keys to tasks, got {type(doc).__name__}")
    tasks: list[Task] = []
    invalid: list[InvalidTask] = []
    for key, entries in doc.items():
        try:
            category = Category(str(key))
        except ValueError:
            known = [c.value for c in Category]
            invalid.append(InvalidTask(str(key), f"unknown category key {key!r}{did_you_mean(key, known)} "
                                                 f"(known: {', '.join(known)})", source))
            continue
        if not isinstance(entries, Mapping):
            invalid.append(InvalidTask(str(key), f"category {key!r} should map task numbers to tasks", source))
            continue
        for index, raw in entries.items():
            task_id = f"{category.key}/{index}"
            if isinstance(index, bool) or not isinstance(index, (int, str)) or not str(index).strip():
                invalid.append(InvalidTask(task_id, f"task number {index!r} is not a number or a name", source))
                continue
            if len(task_id) > MAX_ID:
                invalid.append(InvalidTask(task_id[:MAX_ID - 3] + "...", f"task id of {len(task_id)} characters "
                                                                        f"(at most {MAX_ID})", source))
                continue
            try:
                tasks.append(parse_task(task_id, category, raw, source, seed))
            except TaskFormatError as e:
                invalid.append(InvalidTask(task_id, str(e), source))
    return tasks, invalid


def _coord(value, name: str, rng: random.Random, notes: list[str], color: str) -> float:
    if isinstance(value, list):
        lo, hi = sorted(float(v) for v in value)
        v = rng.uniform(lo, hi)
        notes.append(f"bowl {color!r}: {name} sampled as {v:.3f} from the range [{lo}, {hi}]")
        return v
    return float(value)


def _bowl(raw, i: int, rng: random.Random, notes: list[str]) -> Bowl:
    if raw.type != "bowl":
        raise TaskFormatError(f"container {i + 1} has type {raw.type!r}; only bowls are supported")
    color, note = normalise_container_color(raw.color)
    if note:
        notes.append(note)
    x = _coord(raw.x, "x", rng, notes, color)
    y = _coord(raw.y, "y", rng, notes, color)
    colorcode = raw.colorcode or DEFAULT_COLORCODES.get(color, "grey")
    food = raw.food
    if food is None:
        return Bowl(color, colorcode, x, y)
    if food.position is not None and food.position != [1, 1]:
        notes.append(f"bowl {color!r}: pile position {food.position} ignored; piles are centred in their bowl")
    ftype = food.type.strip().lower() if isinstance(food.type, str) else food.type
    names = [food.foodname] if isinstance(food.foodname, str) else list(food.foodname)
    codes = [food.colorcode] if isinstance(food.colorcode, str) else list(food.colorcode)
    amount = food.amount
    if ftype in _TOFU_TYPES:
        if names:
            notes.append(
                f"tofu bowl {color!r} also lists {', '.join(map(str, names))} (amount {amount}); "
                "ignored: food type None means the bowl holds tofu pudding"
            )
        return Bowl(color, colorcode, x, y, tofu=True)
    if ftype not in _BALL_TYPES:
        raise TaskFormatError(f"bowl {color!r}: unknown food type {food.type!r} (expected 'ball' or None)")
    if not names:
        if amount:
            raise TaskFormatError(f"bowl {color!r} holds {amount} balls but names no topping")
        return Bowl(color, colorcode, x, y)
    if len(set(names)) != len(names):
        raise TaskFormatError(f"bowl {color!r} lists the same topping twice")
    share, rest = divmod(amount, len(names))
    tops = tuple(
        Topping(str(n), str(codes[j]) if j < len(codes) else "grey", share + (1 if j < rest else 0))
        for j, n in enumerate(names)
    )
    return Bowl(color, colorcode, x, y, toppings=tops)


def check_bowls(bowls) -> None:
    """Bowls that share a colour or a spot make a task that cannot be set up."""
    colors = [b.color for b in bowls]
    dup = sorted({c for c in colors if colors.count(c) > 1})
    if dup:
        raise TaskFormatError(f"two bowls share the colour {dup[0]!r}, so skill names would be ambiguous")
    for i, a in enumerate(bowls):
        for b in bowls[i + 1:]:
            d = math.hypot(a.x - b.x, a.y - b.y)
            if overlap(d):
                raise TaskFormatError(f"the {a.color} and {b.color} bowls overlap (centres {d:.3f} m apart; "
                                      f"bowls of radius {num(BOWL_RADIUS)} m need {num(MIN_BOWL_GAP)} m)")


def normalise_answer(answer, colors, notes: list[str]) -> tuple[str, ...]:
    """The reference answer in canonical skill names; repairs are added to ``notes``."""
    steps: list[str] = []
    placeholders = 0
    for pos, a in enumerate(answer, 1):
        skill, note = normalise_skill(a, colors)
        if skill is None:
            if a.strip().lower() == PLACEHOLDER:
                placeholders += 1
                continue
            raise TaskFormatError(f"answer step {pos} {note}; the reference answer cannot be carried out")
        if note:
            notes.append(f"answer step {pos}: {note}")
        steps.append(skill)
    if placeholders:
        notes.append(f"dropped {placeholders} placeholder {PLACEHOLDER!r} step(s) from the answer")
    if DONE in steps and steps.index(DONE) != len(steps) - 1:
        cut = len(steps) - steps.index(DONE) - 1
        steps = steps[: steps.index(DONE) + 1]
        notes.append(f"ignored {cut} answer step(s) after DONE")
    if not steps:
        raise TaskFormatError("the answer is empty")
    if steps[-1] != DONE:
        steps.append(DONE)
        notes.append("the answer ends without DONE; DONE appended")
    return tuple(steps)


def parse_task(task_id: str, category: Category, raw, source: str = "", seed: int = 0) -> Task:
    """Read one task of the v1 schema; raises TaskFormatError when it cannot be used."""
    if not isinstance(raw, Mapping):
        raise TaskFormatError("the task is not a mapping")
    try:
        spec = V1Task.model_validate(dict(raw))
    except ValidationError as e:
        raise TaskFormatError(one_line(e)) from None
    notes: list[str] = []
    if not spec.instruction.strip():
        raise TaskFormatError("the task has no instruction")
    if not spec.containers:
        raise TaskFormatError("the task has no containers")
    rng = random.Random(f"{task_id}:{seed}")
    bowls = tuple(_bowl(c, i, rng, notes) for i, c in enumerate(spec.containers))
    check_bowls(bowls)
    answer = normalise_answer(spec.answer, [b.color for b in bowls], notes)
    return Task(
        id=task_id,
        category=category,
        instruction=spec.instruction.strip(),
        answer=answer,
        bowls=bowls,
        tool=tuple(spec.tool or ["spoon"]),
        source=source,
        notes=tuple(notes),
    )
