"""The paper's result table: success % per category (rows) and planner (columns); for tasks
tagged with constraints (the ``quarc-plus`` tier) the same per constraint."""

from __future__ import annotations

from collections import defaultdict

from quarc.tasks.model import CONSTRAINTS, TABLE_ORDER


def success_table(rows, planners=None) -> dict:
    """``rows``: dicts with ``category`` (paper title), ``planner`` and ``success``.

    Returns ``{planner: {category: {"success": k, "episodes": n, "rate": pct, "errors": e},
    "Average": ...}}``; the average is over episodes. An episode that ended in an error (a dead
    server, a crash) is no score of the planner: it is counted in ``errors``, not in ``episodes``.
    """
    acc: dict = defaultdict(lambda: defaultdict(lambda: [0, 0, 0]))
    for r in rows:
        if r.get("invalid"):
            continue
        cell = acc[r["planner"]][r["category"]]
        if r.get("error"):
            cell[2] += 1
            continue
        cell[0] += bool(r["success"])
        cell[1] += 1

    def entry(k, n, e):
        return {"success": k, "episodes": n, "rate": round(100.0 * k / n, 1) if n else None, "errors": e}

    out = {}
    for p in planners or sorted(acc):
        cats = acc.get(p, {})
        table = {c: entry(*v) for c, v in cats.items()}
        table["Average"] = entry(*(sum(v[i] for v in cats.values()) for i in range(3)))
        out[p] = table
    return out


def constraint_table(rows, planners=None) -> dict:
    """The success table by constraint: ``{planner: {constraint: entry, "All tagged": entry}}``.
    A task counts in every constraint it carries (``constraints`` of its row), so the constraint
    rows overlap; rows without constraints (QuARC v1, the ``quarc`` suite) are not in it, and the
    table is empty (``{}``) when no row carries any."""
    tagged = [r for r in rows if r.get("constraints")]
    if not tagged:
        return {}
    spread = [dict(r, category=c) for r in tagged for c in r["constraints"]]
    table = success_table(spread, planners)
    every = success_table(tagged, planners)
    for p, t in table.items():
        t["All tagged"] = every[p]["Average"]
        del t["Average"]
    return table


def constraint_order(table: dict) -> list[str]:
    """The constraints present in ``table``, in :data:`CONSTRAINTS` order, then ``All tagged``."""
    present = {c for t in table.values() for c in t}
    return [c for c in CONSTRAINTS if c in present] + ["All tagged"]


def cell_text(v: dict | None) -> str:
    """``75.0 (3/4)``; errored episodes apart: ``50.0 (1/2) (3 errors)``, ``0/0 (5 errors)``."""
    if not v or (not v["episodes"] and not v.get("errors")):
        return "-"
    text = f"{v['rate']:.1f} ({v['success']}/{v['episodes']})" if v["episodes"] else "0/0"
    e = v.get("errors") or 0
    return text + (f" ({e} error{'s' if e != 1 else ''})" if e else "")


def markdown(table: dict, constraints: dict | None = None) -> str:
    """The table as Markdown; with ``constraints`` (:func:`constraint_table`, non-empty) a second
    table by constraint follows."""
    text = _markdown_categories(table)
    if constraints:
        planners = list(constraints)
        lines = ["", "By constraint (a task counts in each constraint it carries):", "",
                 "| constraint | " + " | ".join(planners) + " |", "|---|" + "---|" * len(planners)]
        for c in constraint_order(constraints):
            lines.append(f"| {c} | " + " | ".join(cell_text(constraints[p].get(c)) for p in planners) + " |")
        text += "\n" + "\n".join(lines)
    return text


def _markdown_categories(table: dict) -> str:
    planners = list(table)
    cats = [c.title for c in TABLE_ORDER if any(c.title in table[p] for p in planners)] + ["Average"]
    lines = ["| category | " + " | ".join(planners) + " |", "|---|" + "---|" * len(planners)]
    for c in cats:
        cells = []
        for p in planners:
            cells.append(cell_text(table[p].get(c)))
        lines.append(f"| {c} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def robustness_markdown(recovery: dict | None, perturbation: dict | None) -> str:
    """The recovery rate by category (runs with ``--faults``: episodes in which at least one fault
    struck, and how many still succeeded) and success with and without a perturbed object list
    (runs with ``--perturb``), as Markdown; ``""`` when the run had neither."""
    text = ""
    if recovery:
        text += "\n\nRecovery rate (episodes with at least one injected fault that still succeeded):\n\n"
        text += _markdown_categories(recovery)
    if perturbation:
        planners = list(perturbation)
        lines = ["", "", "Success with and without a perturbed object list:", "",
                 "| object list | " + " | ".join(planners) + " |", "|---|" + "---|" * len(planners)]
        for c in ("clean", "perturbed"):
            lines.append(f"| {c} | " + " | ".join(cell_text(perturbation[p].get(c)) for p in planners) + " |")
        text += "\n".join(lines)
    return text
