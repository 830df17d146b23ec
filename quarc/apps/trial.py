"""``quarc models try``: a model planner closed loop on a few tasks, with every trace."""

from __future__ import annotations

from collections.abc import Callable, Sequence
import os
from pathlib import Path

from quarc.eval.episode import run_episode
from quarc.eval.rows import row_line
from quarc.files import append_whole
from quarc.planners import create_for_run
from quarc.suites import load_tasks


def try_model(model, task_ids: Sequence[str] | None = None, planner: str = "cot-sc-sa", tasks: str = "quarc",
              constrain: bool = True, max_tokens: int | None = None, step_limit: int | None = None,
              planner_options: dict | None = None, out: str | Path | None = None,
              say: Callable[[str], None] = print) -> list[dict]:
    """Run ``planner`` on ``model`` for each task; one result row (with traces) per episode.

    ``constrain`` and ``max_tokens`` are run settings: the planner takes them if its class
    declares them (:attr:`quarc.planners.base.Planner.run_settings`). ``planner_options`` are
    asked for by name: one the planner does not take is refused."""
    settings = {"constrain": constrain, "max_tokens": max_tokens}
    ts = load_tasks(tasks)
    ids = list(task_ids) if task_ids else [ts.tasks[0].id]
    rows = []
    fd = None
    if out is not None:  # JSON Lines: each row appended whole (a failed write is cut back)
        Path(out).parent.mkdir(parents=True, exist_ok=True)
        fd = os.open(out, os.O_WRONLY | os.O_CREAT | os.O_TRUNC | os.O_APPEND, 0o644)
    try:
        for tid in ids:
            p = create_for_run(planner, settings, model, **(planner_options or {}))
            ep = run_episode(ts.get(tid), p, step_limit=step_limit)
            row = ep.to_dict()
            row["model"] = getattr(model, "name", None) or "?"
            row["backend_config"] = model.config() if hasattr(model, "config") else None
            row["steps_trace"] = [s.to_dict() for s in ep.steps]
            if ep.error:
                row["error_kind"] = ep.error_kind
            rows.append(row)
            if fd is not None:
                append_whole(fd, row_line(row, "trial"))
            cached = ep.stats.cached_calls
            verdict = "error (no score)" if ep.error else ("success" if ep.verdict.success else "failure")
            say(f"{tid}: {verdict} in {len(ep.steps)} steps, "
                f"{ep.model_calls} model calls ({cached} from the cache), {ep.tokens} tokens, {ep.wall_s:.1f} s")
            say(f"    plan: {' '.join(ep.plan) or '-'}")
            for r in ep.verdict.reasons:
                say(f"    {r}")
    finally:
        if fd is not None:
            os.close(fd)
    return rows


def errors_line(rows) -> str | None:
    """One line for the episodes of ``rows`` that ended in an error (a dead server, a failed
    request): they are no score of the model, and the command exits non-zero."""
    n = sum(1 for r in rows if r.get("error"))
    if not n:
        return None
    return f"{n} of {len(rows)} episode(s) ended in errors (not scored; see their 'error')"
