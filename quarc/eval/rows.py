"""One row type for every result quarc writes: eval episodes, replayed plans, model trials,
episodes that could not run, and tasks that could not be used.

:class:`ResultRow` is the schema; :func:`check_row` validates a row (a dict, as the writers
build it) for its kind and :func:`row_line` turns it into the JSON line that is written, so that
everything written can be read back by :func:`parse_row` with the same schema. A row that does
not validate is a bug of the writer (raised) or a corrupt line of a file (set aside by the
readers, never scored).

Kinds and what they must carry:

- ``eval``: ``task, category, planner, model, seed, success, reasons, steps, model_calls,
  tokens, cost_usd, wall_s, trace`` (``model`` is the model's name for the planners that use one,
  null for the model-free planners; an episode that could not run has ``error`` and
  ``error_kind`` and is not a success);
- ``replay``: ``task, category, success, steps, reference_steps, reasons, plan``;
- ``trial``: ``task, planner, model, success, reasons, steps``;
- ``invalid``: ``task, invalid: true, error`` (a task or a plan that could not be used).

Every eval row is built by :func:`eval_row` (through :func:`episode_row` for an episode that ran
and :func:`error_row` for one that could not): the same fields in every row, its statistics from
the episode's typed :class:`~quarc.planners.stats.EpisodeStats`, never from a planner's trace;
an invalid row by :func:`invalid_row`.
"""

from __future__ import annotations

import json
from typing import Annotated, Any, Literal

from pydantic import Field, ValidationError, model_validator

from quarc.errors import QuarcError
from quarc.models.base import ModelError, ModelUnavailable
from quarc.planners.stats import EpisodeStats
from quarc.strict import Strict, one_line
from quarc.tasks.limits import MAX_ID
from quarc.tasks.model import Category

Count = Annotated[int, Field(ge=0)]
Seconds = Annotated[float, Field(ge=0)]

#: Why an episode could not be scored: the model server could not be reached (``unavailable``),
#: it answered with an error (``model``), or something else failed (``harness``).
ErrorKind = Literal["unavailable", "model", "harness"]

REQUIRED = {
    "eval": ("task", "category", "planner", "model", "seed", "success", "reasons", "steps", "model_calls",
             "tokens", "cost_usd", "wall_s", "trace"),
    "replay": ("task", "category", "success", "steps", "reference_steps", "reasons", "plan"),
    "trial": ("task", "planner", "model", "success", "reasons", "steps"),
    "invalid": ("task", "invalid", "error"),
}
Kind = Literal["eval", "replay", "trial", "invalid"]


class Unsolvable(Strict):
    """The step after which the goal could no longer be reached (:mod:`quarc.eval.noreturn`)."""

    step: Annotated[int, Field(ge=1)]
    skill: Annotated[str, Field(min_length=1)]
    bowl: str | None = None  # the bowl of a move, or the bowl the hand was at


class ResultRow(Strict):
    task: Annotated[str, Field(min_length=1, max_length=MAX_ID)]
    category: str | None = None
    category_key: str | None = None
    planner: str | None = None
    model: str | None = None
    seed: int | None = None
    success: bool | None = None
    reasons: list[str] = []
    steps: Count | None = None
    reference_steps: Count | None = None
    plan: list[str] = []
    done: bool | None = None
    error: str | None = None
    error_kind: ErrorKind | None = None
    invalid: bool | None = None
    model_calls: Count = 0
    tokens: Count = 0
    cost_usd: Annotated[float, Field(ge=0)] | None = None
    wall_s: Seconds = 0.0
    trace: str | None = None
    calls_per_step: Annotated[float, Field(ge=0)] = 0.0
    cached_calls: Count = 0
    images_dropped: Count = 0
    discrepancies: Count = 0
    replans: Count = 0
    infeasible_executed: Count = 0
    notes: list[str] = []
    constraints: list[str] | None = None  # the task's constraint tags (quarc-plus); absent for untagged tasks
    variant_of: str | None = None  # --paraphrases / --jitter: the task this episode's task varies
    paraphrase: Count | None = None  # which phrasing (0: the task's own)
    jitter: Count | None = None  # which layout (0: the task's own)
    effects: list[str] = []
    faults: dict[str, Annotated[float, Field(ge=0.0, le=1.0)]] | None = None  # --faults of the run; absent without
    injected: list[dict[str, Any]] | None = None  # the faults that struck (step, fault, skill, effect)
    perturb: dict[str, Annotated[float, Field(ge=0.0, le=1.0)]] | None = None  # --perturb of the run; absent without
    perturbed: list[dict[str, Any]] | None = None  # what the planner's object list got wrong
    backend_config: dict[str, Any] | None = None  # trial rows: the model's settings (no secrets)
    steps_trace: list[dict[str, Any]] | None = None  # trial rows: every step with its trace
    unsolvable_from: Unsolvable | None = None  # absent while the goal stayed reachable (and in older rows)
    unsolvable_unknown: list[Annotated[int, Field(ge=1)]] | None = None  # steps the search's cap left undecided

    @model_validator(mode="after")
    def _consistent(self):
        if self.invalid:
            if not self.error:
                raise ValueError("an invalid row must say why (error)")
            return self
        if self.error and self.success:
            raise ValueError("a row with an error cannot be a success")
        if self.success and self.done is False:
            raise ValueError("a success must have ended with DONE")
        return self


def tags(task) -> dict:
    """``{"constraints": [...]}`` for a tagged task (quarc-plus), ``{}`` otherwise: rows of
    untagged tasks stay exactly as they were; a robustness variant adds ``variant_of`` and its
    ``paraphrase`` and/or ``jitter`` index."""
    out = {"constraints": list(task.constraints)} if task.constraints else {}
    if getattr(task, "variant_of", None):
        out["variant_of"] = task.variant_of
        out.update({k: getattr(task, k) for k in ("paraphrase", "jitter") if getattr(task, k) is not None})
    return out


def _missing(d: dict, kind: str) -> list[str]:
    return [k for k in REQUIRED[kind] if k not in d]


def check_row(d: dict, kind: Kind) -> ResultRow:
    """Validate ``d`` as a row of ``kind``; ``ValueError`` with one line when it is not one."""
    if not isinstance(d, dict):
        raise ValueError(f"a result row is a JSON object, not a {type(d).__name__}")
    missing = _missing(d, kind)
    if missing:
        raise ValueError(f"not a {kind} row: missing {', '.join(missing)}")
    try:
        return ResultRow.model_validate(d)
    except ValidationError as e:
        raise ValueError(one_line(e)) from None


def row_line(d: dict, kind: Kind) -> str:
    """The JSON line (with its newline) that stores row ``d``; validates it first (a writer bug
    raises here instead of writing a row that could not be read back)."""
    check_row(d, kind)
    return json.dumps(d, allow_nan=False) + "\n"


def parse_row(line: str | bytes, kind: Kind) -> dict:
    """The row stored in ``line``; ``ValueError`` with the reason when it is not one."""
    try:
        d = json.loads(line, parse_constant=_no_constant)
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise ValueError(f"not JSON: {e}") from None
    except RecursionError:
        raise ValueError("not JSON: nested too deeply") from None
    check_row(d, kind)
    return d


def _no_constant(name: str):
    raise ValueError(f"{name} is not a number")


def error_kind(exc: BaseException | None, message: str = "") -> str:
    """The :data:`ErrorKind` of an exception an episode ended with."""
    if isinstance(exc, ModelUnavailable):
        return "unavailable"
    if isinstance(exc, ModelError):
        return "model"
    return "harness"


def outcome(row: dict) -> str:
    """``success``, ``failure`` or ``error``: an episode that ended in an error (a dead server, a
    crash) is no failure of the planner, and every view says so (no score counts it)."""
    if row.get("error"):
        return "error"
    return "success" if row.get("success") else "failure"


def score(rows) -> dict:
    """``{"success": k, "scored": n, "errors": e, "rate": 100 k / n or None}`` of ``rows``: the
    success rate over the episodes that did not end in an error (as the tables count)."""
    kinds = [outcome(r) for r in rows]
    k, e = kinds.count("success"), kinds.count("error")
    n = len(kinds) - e
    return {"success": k, "scored": n, "errors": e, "rate": round(100.0 * k / n, 1) if n else None}


def eval_row(task: str, category: str, planner: str, model: str | None, seed: int, *, stats: EpisodeStats | None,
             success: bool = False, reasons=(), steps: int = 0, reference_steps: int | None = None,
             wall_s: float = 0.0, trace: str | None = None, plan=(), done: bool = False, error: str | None = None,
             error_kind: str | None = None, infeasible_executed: int = 0, extra: dict | None = None) -> dict:
    """The eval row of an episode; every eval row has these fields (``extra``: the task's tags,
    the run's faults and perturbations and the reachability, where they apply). ``stats`` None:
    nothing is known of what ran (no call counted, the cost unknown)."""
    known = stats if stats is not None else EpisodeStats()
    return {
        "task": task, "category": category, "planner": planner, "model": model, "seed": seed,
        "success": success, "reasons": list(reasons), "steps": steps, "reference_steps": reference_steps,
        "model_calls": known.model_calls, "tokens": known.tokens, "cost_usd": known.cost_usd if stats else None,
        "wall_s": round(wall_s, 3), "trace": trace, "plan": list(plan), "done": done, "error": error,
        "error_kind": error_kind if error else None, "calls_per_step": known.calls_per_step(steps),
        "cached_calls": known.cached_calls, "images_dropped": known.images_dropped,
        "discrepancies": known.discrepancies, "replans": known.replans, "infeasible_executed": infeasible_executed,
        **(extra or {}),
    }


def episode_row(ep, model: str | None, seed: int, wall_s: float, trace: str | None, extra: dict | None = None) -> dict:
    """The row of episode ``ep`` (a :class:`quarc.eval.episode.Episode`) whose trace is ``trace``."""
    v = ep.verdict
    return eval_row(ep.task.id, ep.task.category.title, ep.planner, model, seed, stats=ep.stats,
                    success=v.success, reasons=v.reasons, steps=v.steps, reference_steps=v.reference_steps,
                    wall_s=wall_s, trace=trace, plan=ep.plan, done=ep.done, error=ep.error, error_kind=ep.error_kind,
                    infeasible_executed=sum(1 for s in ep.steps if s.outcome is not None and not s.outcome.feasible),
                    extra={**tags(ep.task), **(extra or {})})


def error_row(planner: str, task: str, seed: int, model: str | None, exc: BaseException) -> dict:
    """The row of an episode that could not run (``exc`` was raised around it, perhaps before its
    task was read): no success, no step, its error and :data:`ErrorKind`; the category as far as
    the task id names one."""
    try:
        category = Category.parse(task.split("/")[0]).title if "/" in task else ""
    except QuarcError:
        category = ""
    msg = f"{type(exc).__name__}: {exc}"
    return eval_row(task, category, planner, model, seed, stats=None, reasons=[f"the episode could not run: {msg}"],
                    error=msg, error_kind=error_kind(exc))


def invalid_row(task: str, error: str) -> dict:
    """The row of a task or a plan that could not be used (kind ``invalid``): never scored."""
    return {"task": task, "invalid": True, "error": error}
