"""A model planner closed loop on a few tasks: ``quarc models try`` and the offline model demo.

:func:`model_demo` is what ``make demo`` can run after the model-free planners: the paper's
planner (``cot-sc-sa``) on the embedded Gemma model, grammar-constrained, behind the answer
cache (so a second ``make demo`` costs nothing and prints the same), with no network and no
key.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from pathlib import Path


def try_model(model, task_ids: Sequence[str] | None = None, planner: str = "cot-sc-sa", tasks: str = "quarc",
              constrain: bool = True, max_tokens: int | None = None, step_limit: int | None = None,
              planner_options: dict | None = None, out: str | Path | None = None,
              say: Callable[[str], None] = print) -> list[dict]:
    """Run ``planner`` on ``model`` for each task; one result row (with traces) per episode."""
    from quarc.eval.episode import run_episode
    from quarc.eval.rows import row_line
    from quarc.planners import create
    from quarc.tasks import load_tasks

    ts = load_tasks(tasks)
    ids = list(task_ids) if task_ids else [ts.tasks[0].id]
    rows = []
    f = None
    if out is not None:
        Path(out).parent.mkdir(parents=True, exist_ok=True)
        f = open(out, "w", encoding="utf-8")
    try:
        for tid in ids:
            p = create(planner, model=model, constrain=constrain, max_tokens=max_tokens, **(planner_options or {}))
            ep = run_episode(ts.get(tid), p, step_limit=step_limit)
            row = ep.to_dict()
            row["model"] = getattr(model, "name", None) or "?"
            row["backend_config"] = model.config() if hasattr(model, "config") else None
            row["steps_trace"] = [s.to_dict() for s in ep.steps]
            if ep.error:
                row["error_kind"] = ep.error_kind
            rows.append(row)
            if f:
                f.write(row_line(row, "trial"))
                f.flush()
            calls = [c for s in ep.steps for c in s.trace.get("calls", [])]
            cached = sum(1 for c in calls if c.get("cached"))
            verdict = "error (no score)" if ep.error else ("success" if ep.verdict.success else "failure")
            say(f"{tid}: {verdict} in {len(ep.steps)} steps, "
                f"{ep.model_calls} model calls ({cached} from the cache), {ep.tokens} tokens, {ep.wall_s:.1f} s")
            say(f"    plan: {' '.join(ep.plan) or '-'}")
            for r in ep.verdict.reasons:
                say(f"    {r}")
    finally:
        if f:
            f.close()
    return rows


def errors_line(rows) -> str | None:
    """One line for the episodes of ``rows`` that ended in an error (a dead server, a failed
    request): they are no score of the model, and the command exits non-zero."""
    n = sum(1 for r in rows if r.get("error"))
    if not n:
        return None
    return f"{n} of {len(rows)} episode(s) ended in errors (not scored; see their 'error')"


def model_demo(out: str | Path = "runs/demo", task_ids: Sequence[str] = ("general_easy/1",),
               planner: str = "cot-sc-sa", cache: str = "readwrite", cache_path: str | Path | None = None,
               max_tokens: int = 96, step_limit: int | None = 6, say: Callable[[str], None] = print) -> list[dict]:
    """The paper's planner on the embedded model, offline; writes ``out/model_episodes.jsonl``."""
    from quarc.models.registry import create_cached

    model = create_cached("local", cache=cache, cache_path=cache_path)
    say(f"\nThe whole loop on a real model, offline: {planner} on the embedded Gemma 3 270M (llama.cpp, "
        f"text only, grammar-constrained answers; cache {cache})")
    t0 = time.perf_counter()
    rows = try_model(model, task_ids, planner, constrain=True, max_tokens=max_tokens, step_limit=step_limit,
                     planner_options={"max_replans": 1}, out=Path(out) / "model_episodes.jsonl", say=say)
    stats = model.stats() if hasattr(model, "stats") else {}
    say(f"{len(rows)} episode(s) in {time.perf_counter() - t0:.1f} s" + (
        f"; model calls {stats['calls']}, cache hits {stats['hits']}" if stats else ""))
    return rows
