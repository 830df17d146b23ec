"""The skill vocabulary of the paper's Appendix A: the names, and turning loose spellings into them.

Only names live here (the task files and the v1 reader need them); what each skill needs and does
is its spec in :mod:`quarc.world.specs`, how the arm does it in MuJoCo its module in
:mod:`quarc.skills`. :func:`kind` is the one place that tells which skill a name is.
"""

from __future__ import annotations

import re

from quarc.tasks.colors import canonical, closest
from quarc.tasks.limits import MAX_SKILL_CHARS

DONE = "DONE"
GRASP_SPOON = "grasp_spoon"
PUT_SPOON_BACK = "put_spoon_back"
SCOOP = "scoop"
DROP_FOOD = "drop_food"
STIR = "stir"
PULL_BOWL_CLOSER = "pull_bowl_closer"
OPEN_DUMBWAITER = "open_dumbwaiter"
CLOSE_DUMBWAITER = "close_dumbwaiter"
PUT_BOWL_INTO_DUMBWAITER = "put_bowl_into_dumbwaiter"
START_DUMBWAITER = "start_dumbwaiter"
#: The kind of every ``move_to_<color>_bowl`` skill (one spec, one MuJoCo module for all colours).
MOVE_TO_BOWL = "move_to_<color>_bowl"

#: Every kind of skill, in the order of the paper's Appendix A (the prompt describes them so).
KINDS = (
    GRASP_SPOON, PUT_SPOON_BACK, MOVE_TO_BOWL, SCOOP, DROP_FOOD, STIR, PULL_BOWL_CLOSER,
    OPEN_DUMBWAITER, CLOSE_DUMBWAITER, PUT_BOWL_INTO_DUMBWAITER, START_DUMBWAITER, DONE,
)

#: The skills that do not name a bowl, in the paper's lettering order (A. scoop ... K. put spoon back).
BASE_SKILLS = (
    SCOOP, STIR, DROP_FOOD, PULL_BOWL_CLOSER, OPEN_DUMBWAITER, CLOSE_DUMBWAITER,
    START_DUMBWAITER, PUT_BOWL_INTO_DUMBWAITER, DONE, GRASP_SPOON, PUT_SPOON_BACK,
)

_MOVE = re.compile(r"^move_to_(?:the_)?([a-z]+)_bowl$")
PLACEHOLDER = "empty"
_BASE = frozenset(BASE_SKILLS)


def kind(skill: str) -> str | None:
    """The kind of a canonical skill name (``move_to_red_bowl`` -> :data:`MOVE_TO_BOWL`,
    ``scoop`` -> ``scoop``), None when it names no skill. Specs and MuJoCo modules are keyed by it."""
    if skill in _BASE:
        return skill
    return MOVE_TO_BOWL if _MOVE.match(skill) else None


def move_skill(color: str) -> str:
    return f"move_to_{color}_bowl"


def move_target(skill: str) -> str | None:
    """The colour a ``move_to_<color>_bowl`` skill names, else None."""
    m = _MOVE.match(skill)
    return m.group(1) if m else None


def skill_set(colors) -> tuple[str, ...]:
    """The full skill set of a task with bowls of these colours, in lettering order."""
    return BASE_SKILLS + tuple(move_skill(c) for c in colors)


def letter(i: int) -> str:
    """0 -> 'A', 25 -> 'Z', 26 -> 'AA'."""
    s = ""
    i += 1
    while i:
        i, r = divmod(i - 1, 26)
        s = chr(65 + r) + s
    return s


def _squash(raw: str) -> str:
    s = raw.strip().strip("`'\".,;:!*[]()").strip()
    if s.upper() == DONE:
        return DONE
    s = s.lower()
    s = re.sub(r"[\s\-]+", "_", s)
    return s


def normalise_skill(raw: str, colors, fuzzy: bool = True) -> tuple[str | None, str | None]:
    """Map a loosely written skill to a canonical one for a table with bowls ``colors``.

    Returns ``(skill, note)``: ``skill`` is None when the text names no skill (then ``note`` says
    why); ``note`` is set whenever the text was changed in a way worth reporting (a colour typo
    repaired, a spelling variant). ``"move to grey bowl"`` and ``"grasp spoon"`` are accepted.
    """
    colors = tuple(colors)
    if len(raw) > MAX_SKILL_CHARS:  # bounded work: no skill is this long
        return None, f"{raw[:40]!r}... ({len(raw)} characters) is not a skill"
    s = _squash(raw)
    if s == PLACEHOLDER:
        return None, f"placeholder step {raw!r} dropped"
    if s in BASE_SKILLS:
        return s, None
    m = _MOVE.match(s)
    if m:
        c0 = m.group(1)
        c = canonical(c0)
        if c in colors:
            return move_skill(c), (None if c == c0 else f"{raw!r} read as {move_skill(c)!r}")
        fixed = closest(c, colors) if fuzzy else None
        if fixed is not None:
            return move_skill(fixed), f"{raw!r} names no bowl on the table; read as {move_skill(fixed)!r} (typo)"
        return None, f"{raw!r} names a {c} bowl, but the table has {', '.join(colors)} bowls"
    # close misspellings of base skills ("drop_fod", "grasp_spon"); short words must be closer
    fixed = closest(s, [b for b in BASE_SKILLS if b != DONE], max_distance=2 if len(s) >= 8 else 1) if fuzzy else None
    if fixed is not None:
        return fixed, f"{raw!r} read as {fixed!r}"
    return None, f"{raw!r} is not a skill"


def normalise_plan(plan, colors) -> tuple[list[str], list[str]]:
    """Canonical skill names for ``plan``, and a note for each change.

    Placeholder ``empty`` steps are dropped; text that names no skill is kept as it is (it will
    be executed as a step with no effect); steps after DONE are ignored; a plan without DONE
    ends with one.
    """
    steps, notes = [], []
    for i, raw in enumerate(plan, 1):
        skill, note = normalise_skill(raw, colors)
        if skill is None and raw.strip().lower() == PLACEHOLDER:
            notes.append(f"step {i}: {note}")
            continue
        if note:
            notes.append(f"step {i}: {note}")
        steps.append(skill if skill is not None else raw)
        if skill == DONE:
            if i < len(plan):
                notes.append(f"ignored {len(plan) - i} step(s) after DONE")
            break
    if not steps or steps[-1] != DONE:
        steps.append(DONE)
        notes.append("the plan does not end with DONE; its end is taken as DONE")
    return steps, notes
