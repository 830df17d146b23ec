"""Skill names of the paper's Appendix A, and turning loose spellings into them."""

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

#: The skills that do not name a bowl, in the paper's lettering order (A. scoop ... K. put spoon back).
BASE_SKILLS = (
    SCOOP, STIR, DROP_FOOD, PULL_BOWL_CLOSER, OPEN_DUMBWAITER, CLOSE_DUMBWAITER,
    START_DUMBWAITER, PUT_BOWL_INTO_DUMBWAITER, DONE, GRASP_SPOON, PUT_SPOON_BACK,
)

#: One line per skill, in the project's own words (used by prompts and ``quarc tasks show``).
DESCRIPTIONS = {
    GRASP_SPOON: "take the spoon out of the tool holder; the gripper must be empty",
    PUT_SPOON_BACK: "return the spoon to the tool holder",
    "move_to_<color>_bowl": "move the hand to that bowl, before scooping, dropping, stirring or pulling",
    SCOOP: "scoop food from the bowl the hand is at, with the spoon",
    DROP_FOOD: "tip the food on the spoon into the bowl the hand is at",
    STIR: "stir the food in the bowl the hand is at",
    PULL_BOWL_CLOSER: "with an empty gripper, pull the bowl the hand is at to the middle of the table",
    OPEN_DUMBWAITER: "open the dumbwaiter door",
    CLOSE_DUMBWAITER: "close the dumbwaiter door",
    PUT_BOWL_INTO_DUMBWAITER: "with an empty gripper, put the bowl the hand is at into the dumbwaiter",
    START_DUMBWAITER: "send the dumbwaiter up",
    DONE: "the instruction is complete; stop",
}

_MOVE = re.compile(r"^move_to_(?:the_)?([a-z]+)_bowl$")
PLACEHOLDER = "empty"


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
