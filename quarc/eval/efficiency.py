"""Efficiency beside success, and the episodes that became unsolvable.

:func:`efficiency_table`, per planner and category (and ``Average``, over episodes):

- ``spl``: success weighted by path length, as SPL in embodied navigation: each episode counts
  ``reference_steps / max(reference_steps, steps)`` if it succeeded, 0 otherwise; the mean;
- ``extra_steps``: the mean of ``steps - reference_steps`` over the successes (negative when
  the successes were shorter than the reference);
- ``calls_per_success``, ``tokens_per_success``, ``cost_per_success``: model calls, tokens and
  cost (US$) of all the cell's episodes, divided by its successes (None without a success; cost
  None also when some episode that called a model has no known cost).

Steps count DONE, as the judge does. An episode that ended in an error is no score of the planner
(:func:`quarc.eval.table.success_table`): it is left out of every figure, numerators and
denominators alike, and counted in ``errors``.

:func:`unsolvable_list`: every row with ``unsolvable_from`` (:mod:`quarc.eval.noreturn`).
"""

from __future__ import annotations

from collections import defaultdict

from quarc.eval.noreturn import unsolvable_text
from quarc.eval.rows import outcome
from quarc.planners.stats import total_cost
from quarc.tasks.model import TABLE_ORDER


def _entry(rows: list[dict]) -> dict:
    scored = [r for r in rows if outcome(r) != "error"]
    wins = [r for r in scored if outcome(r) == "success"]
    n, k = len(scored), len(wins)
    refs_known = all(isinstance(r.get("reference_steps"), int) for r in scored)
    spl = None
    if n and refs_known:
        spl = round(sum(r["reference_steps"] / max(r["reference_steps"], r["steps"], 1) for r in wins) / n, 4)
    extra = round(sum(r["steps"] - r["reference_steps"] for r in wins) / k, 3) if k and refs_known else None
    costs = [r.get("cost_usd") for r in scored]
    cost_known = total_cost((r.get("cost_usd"), r.get("model_calls", 0)) for r in scored) is not None
    return {
        "episodes": n, "success": k, "errors": len(rows) - n, "spl": spl, "extra_steps": extra,
        "calls_per_success": round(sum(r.get("model_calls", 0) for r in scored) / k, 3) if k else None,
        "tokens_per_success": round(sum(r.get("tokens", 0) for r in scored) / k, 1) if k else None,
        "cost_per_success": round(sum(c or 0.0 for c in costs) / k, 6) if k and cost_known else None,
    }


def efficiency_table(rows, planners=None) -> dict:
    """``{planner: {category: entry, "Average": entry}}`` (entries as the module says)."""
    cells: dict = defaultdict(lambda: defaultdict(list))
    for r in rows:
        if r.get("invalid"):
            continue
        cells[r["planner"]][r["category"]].append(r)
    out = {}
    for p in planners or sorted(cells):
        cats = cells.get(p, {})
        order = [c.title for c in TABLE_ORDER if c.title in cats] + sorted(c for c in cats if c not in
                                                                         {t.title for t in TABLE_ORDER})
        table = {c: _entry(cats[c]) for c in order}
        table["Average"] = _entry([r for c in order for r in cats[c]])
        out[p] = table
    return out


def unsolvable_list(rows) -> list[dict]:
    """``[{"task", "planner", "seed", "step", "skill", "bowl", "text"}]`` of the rows that became
    unsolvable, in the rows' order."""
    out = []
    for r in rows:
        u = r.get("unsolvable_from")
        if u and not r.get("invalid"):
            out.append({"task": r["task"], "planner": r.get("planner"), "seed": r.get("seed"), **u,
                        "text": unsolvable_text(u)})
    return out


# --- text -----------------------------------------------------------------------------------------
def _num(v, fmt: str) -> str:
    return "-" if v is None else format(v, fmt)


def _cost(v) -> str:
    return "-" if v is None else f"${v:.4f}"


COLUMNS = ("SPL", "extra steps (successes)", "model calls / success", "tokens / success", "cost / success")


def cells(e: dict) -> list[str]:
    """The entry's figures as text, in :data:`COLUMNS` order."""
    return [_num(e["spl"], ".3f"), _num(e["extra_steps"], "+.2f"), _num(e["calls_per_success"], ".2f"),
            _num(e["tokens_per_success"], ".1f"), _cost(e["cost_per_success"])]


def efficiency_markdown(table: dict) -> str:
    """The efficiency table as Markdown (a row per planner and category); '' when empty."""
    if not table:
        return ""
    lines = ["", "", "Efficiency (SPL: success weighted by reference steps / max(reference, steps taken); "
             "errors left out):", "", "| planner | category | " + " | ".join(COLUMNS) + " |",
             "|---|---|" + "---|" * len(COLUMNS)]
    for p, t in table.items():
        for c, e in t.items():
            lines.append(f"| {p} | {c} | " + " | ".join(cells(e)) + " |")
    return "\n".join(lines)


def unsolvable_markdown(items: list[dict]) -> str:
    """The episodes that became unsolvable, as Markdown lines; '' when none did."""
    if not items:
        return ""
    lines = ["", "", f"Episodes that became unsolvable ({len(items)}; the symbolic model's search):", ""]
    for u in items:
        who = ", ".join(str(x) for x in (u["planner"], f"seed {u['seed']}" if u["seed"] is not None else None) if x)
        lines.append(f"- {u['task']} ({who}): {u['text']}")
    return "\n".join(lines)
