"""Plan files: one JSON object per line, ``{"task": "distance/1", "plan": ["grasp_spoon", ...]}``.

Each line is checked against :class:`PlanLine`: ``task`` (a task id) and ``plan`` (skill names,
as loosely written as a person or a model writes them) are required; ``mutation``, ``label``,
``note``, ``comment`` and ``meta`` may annotate a plan; any other key is refused with "did you mean" (a
misspelt ``plan`` must not pass for a missing one). A line that is not such an object refuses
the whole file with its line number: nothing is judged from a file that may have been misread.
The file is JSON Lines as specified: lines end at ``\n`` (``\r\n`` too), a byte order mark may
open it, and any character a JSON string may hold (U+2028, U+0085, ...) is text inside its line.
Work is bounded: a line longer than :data:`MAX_LINE` characters, a plan of more than
:data:`MAX_PLAN_STEPS` steps or a step longer than :data:`MAX_STEP_CHARS` is refused at once.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any

from pydantic import Field, StringConstraints, ValidationError

from quarc.errors import PlanFileError
from quarc.strict import Strict, one_line
from quarc.tasks.bounded import TooLarge, jsonl_lines, load_strict_json, read_text
from quarc.tasks.limits import MAX_ID, MAX_TEXT

MAX_LINE = 1_000_000  # characters
MAX_FILE_BYTES = 64 * 1024 * 1024  # a plan file (the whole wrong-plan corpus of a 150-task source is a few MB)
MAX_PLAN_STEPS = 1000
MAX_STEP_CHARS = MAX_TEXT

Step = Annotated[str, StringConstraints(max_length=MAX_STEP_CHARS)]


class PlanLine(Strict):
    task: Annotated[str, StringConstraints(min_length=1, max_length=MAX_ID)]
    plan: Annotated[list[Step], Field(max_length=MAX_PLAN_STEPS)]
    mutation: Annotated[str, StringConstraints(max_length=200)] | None = None  # how a wrong plan was made
    label: Annotated[str, StringConstraints(max_length=200)] | None = None
    note: Annotated[str, StringConstraints(max_length=MAX_TEXT)] | None = None
    comment: Annotated[str, StringConstraints(max_length=MAX_TEXT)] | None = None
    meta: dict[str, Any] | None = None


@dataclass(frozen=True)
class PlanEntry:
    task: str
    plan: tuple[str, ...]
    line: int = 0


def parse_plan_line(line: str, where: str) -> PlanEntry:
    """One line of a plan file; :class:`PlanFileError` naming ``where`` when it is not a plan."""
    if len(line) > MAX_LINE:
        raise PlanFileError(f"{where}: the line is {len(line)} characters long (at most {MAX_LINE})")
    try:
        obj = load_strict_json(line)
    except json.JSONDecodeError as e:
        raise PlanFileError(f"{where}: not a JSON object: {e.msg}") from None
    except (ValueError, RecursionError) as e:
        raise PlanFileError(f"{where}: {e}") from None
    if not isinstance(obj, dict):
        raise PlanFileError(f'{where}: each line must be a JSON object {{"task": ..., "plan": [...]}}, '
                            f"not a {type(obj).__name__}")
    if not isinstance(obj.get("task"), str):
        raise PlanFileError(f'{where}: each line needs a "task" id string')
    plan = obj.get("plan")
    if not isinstance(plan, list) or not all(isinstance(x, str) for x in plan):
        raise PlanFileError(f'{where}: "plan" must be a list of skill names (strings)')
    try:
        spec = PlanLine.model_validate(obj)
    except ValidationError as e:
        raise PlanFileError(one_line(e, where)) from None
    return PlanEntry(spec.task, tuple(spec.plan))


def read_plans(path: str | Path) -> list[PlanEntry]:
    """Every plan of the JSONL file ``path``; :class:`PlanFileError` for a file it cannot trust."""
    p = Path(path)
    if p.is_dir():
        raise PlanFileError(f"plan file {p} is a folder")
    try:
        text = read_text(p, MAX_FILE_BYTES)
    except TooLarge as e:
        raise PlanFileError(f"plan file {e}") from None
    except (OSError, UnicodeDecodeError) as e:
        raise PlanFileError(f"cannot read plan file {p}: {e}") from None
    out = []
    for n, line in jsonl_lines(text):  # JSON Lines: only "\n" ends a line (U+2028 in a string is text)
        e = parse_plan_line(line, f"{p}:{n}")
        out.append(PlanEntry(e.task, e.plan, n))
    if not out:
        raise PlanFileError(f"plan file {p} holds no plans")
    return out
