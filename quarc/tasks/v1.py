"""Reader for the original QuARC task files (``category_key -> index -> task``, YAML).

Every quirk of the published files is handled here and reported as a note on the task:
placeholder ``empty`` steps are dropped, ``gray`` is read as ``grey``, colour typos within two
edits of a known colour (containers) or of a colour on the table (answers) are repaired, answers
that end without ``DONE`` get one, and tofu bowls that still list toppings keep only their tofu.
A task that stays inconsistent (its answer names a bowl that is not on the table) is returned as
an :class:`~quarc.tasks.model.InvalidTask` with the reason; reading goes on with the rest.
"""

from __future__ import annotations

import random
from collections.abc import Mapping

from quarc.errors import TaskFormatError
from quarc.tasks.colors import DEFAULT_COLORCODES, normalise_container_color
from quarc.tasks.model import Bowl, Category, InvalidTask, Task, Topping
from quarc.tasks.skills import DONE, PLACEHOLDER, normalise_skill

_TOFU_TYPES = {None, "none", "null", "tofu", "tofu pudding", "tofu_pudding"}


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
            known = ", ".join(c.value for c in Category)
            invalid.append(InvalidTask(str(key), f"unknown category key {key!r} (known: {known})", source))
            continue
        if not isinstance(entries, Mapping):
            invalid.append(InvalidTask(str(key), f"category {key!r} should map task numbers to tasks", source))
            continue
        for index, raw in entries.items():
            task_id = f"{category.key}/{index}"
            try:
                tasks.append(parse_task(task_id, category, raw, source, seed))
            except TaskFormatError as e:
                invalid.append(InvalidTask(task_id, str(e), source))
    return tasks, invalid


def _coord(value, name: str, rng: random.Random, notes: list[str], color: str) -> float:
    if isinstance(value, bool):
        raise TaskFormatError(f"bowl {color!r}: {name} must be a number or a [min, max] range")
    if isinstance(value, (int, float)):
        return float(value)
    if isinstance(value, (list, tuple)) and len(value) == 2 and all(isinstance(v, (int, float)) for v in value):
        lo, hi = sorted(float(v) for v in value)
        v = rng.uniform(lo, hi)
        notes.append(f"bowl {color!r}: {name} sampled as {v:.3f} from the range [{lo}, {hi}]")
        return v
    raise TaskFormatError(f"bowl {color!r}: {name} must be a number or a [min, max] range, got {value!r}")


def _bowl(raw, i: int, rng: random.Random, notes: list[str]) -> Bowl:
    if not isinstance(raw, Mapping):
        raise TaskFormatError(f"container {i + 1} is not a mapping")
    if raw.get("type", "bowl") != "bowl":
        raise TaskFormatError(f"container {i + 1} has type {raw.get('type')!r}; only bowls are supported")
    if "color" not in raw:
        raise TaskFormatError(f"container {i + 1} has no 'color'")
    color, note = normalise_container_color(str(raw["color"]))
    if note:
        notes.append(note)
    for k in ("x", "y"):
        if k not in raw:
            raise TaskFormatError(f"bowl {color!r} has no {k!r} position")
    x = _coord(raw["x"], "x", rng, notes, color)
    y = _coord(raw["y"], "y", rng, notes, color)
    colorcode = str(raw.get("colorcode") or DEFAULT_COLORCODES.get(color, "grey"))
    food = raw.get("food") or {}
    if not isinstance(food, Mapping):
        raise TaskFormatError(f"bowl {color!r}: 'food' must be a mapping")
    ftype = food.get("type")
    ftype = ftype.strip().lower() if isinstance(ftype, str) else ftype
    names = food.get("foodname") or []
    if isinstance(names, str):
        names = [names]
    codes = food.get("colorcode") or []
    if isinstance(codes, str):
        codes = [codes]
    amount = food.get("amount", 0)
    if isinstance(amount, bool) or not isinstance(amount, (int, float)) or amount < 0:
        raise TaskFormatError(f"bowl {color!r}: food amount must be a number >= 0, got {amount!r}")
    amount = int(amount)
    if ftype in _TOFU_TYPES:
        if names:
            notes.append(
                f"tofu bowl {color!r} also lists {', '.join(map(str, names))} (amount {amount}); "
                "ignored: food type None means the bowl holds tofu pudding"
            )
        return Bowl(color, colorcode, x, y, tofu=True)
    if ftype not in ("ball", "balls", "topping", "toppings"):
        raise TaskFormatError(f"bowl {color!r}: unknown food type {food.get('type')!r} (expected 'ball' or None)")
    if not names:
        if amount:
            raise TaskFormatError(f"bowl {color!r} holds {amount} balls but names no topping")
        return Bowl(color, colorcode, x, y)
    share, rest = divmod(amount, len(names))
    tops = tuple(
        Topping(str(n), str(codes[j]) if j < len(codes) else "grey", share + (1 if j < rest else 0))
        for j, n in enumerate(names)
    )
    return Bowl(color, colorcode, x, y, toppings=tops)


def parse_task(task_id: str, category: Category, raw, source: str = "", seed: int = 0) -> Task:
    """Read one task of the v1 schema; raises TaskFormatError when it cannot be used."""
    if not isinstance(raw, Mapping):
        raise TaskFormatError("the task is not a mapping")
    notes: list[str] = []
    instruction = raw.get("instruction")
    if not isinstance(instruction, str) or not instruction.strip():
        raise TaskFormatError("the task has no instruction")
    containers = raw.get("containers")
    if not isinstance(containers, list) or not containers:
        raise TaskFormatError("the task has no containers")
    rng = random.Random(f"{task_id}:{seed}")
    bowls = tuple(_bowl(c, i, rng, notes) for i, c in enumerate(containers))
    colors = [b.color for b in bowls]
    dup = sorted({c for c in colors if colors.count(c) > 1})
    if dup:
        raise TaskFormatError(f"two bowls share the colour {dup[0]!r}, so skill names would be ambiguous")
    answer = raw.get("answer")
    if not isinstance(answer, list) or not all(isinstance(a, str) for a in answer):
        raise TaskFormatError("the task's answer must be a list of skill names")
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
    tool = raw.get("tool") or ["spoon"]
    return Task(
        id=task_id,
        category=category,
        instruction=instruction.strip(),
        answer=tuple(steps),
        bowls=bowls,
        tool=tuple(str(t) for t in tool),
        source=source,
        notes=tuple(notes),
    )
