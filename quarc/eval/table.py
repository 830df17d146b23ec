"""The paper's result table: success % per category (rows) and planner (columns)."""

from __future__ import annotations

from collections import defaultdict

from quarc.tasks.model import TABLE_ORDER


def success_table(rows, planners=None) -> dict:
    """``rows``: dicts with ``category`` (paper title), ``planner`` and ``success``.

    Returns ``{planner: {category: {"success": k, "episodes": n, "rate": pct}, "Average": ...}}``;
    the average is over episodes.
    """
    acc: dict = defaultdict(lambda: defaultdict(lambda: [0, 0]))
    for r in rows:
        if r.get("invalid"):
            continue
        cell = acc[r["planner"]][r["category"]]
        cell[0] += bool(r["success"])
        cell[1] += 1
    out = {}
    for p in planners or sorted(acc):
        cats = acc.get(p, {})
        table = {c: {"success": k, "episodes": n, "rate": round(100.0 * k / n, 1) if n else None} for c, (k, n) in cats.items()}
        k = sum(v[0] for v in cats.values())
        n = sum(v[1] for v in cats.values())
        table["Average"] = {"success": k, "episodes": n, "rate": round(100.0 * k / n, 1) if n else None}
        out[p] = table
    return out


def markdown(table: dict) -> str:
    planners = list(table)
    cats = [c.title for c in TABLE_ORDER if any(c.title in table[p] for p in planners)] + ["Average"]
    lines = ["| category | " + " | ".join(planners) + " |", "|---|" + "---|" * len(planners)]
    for c in cats:
        cells = []
        for p in planners:
            v = table[p].get(c)
            cells.append("-" if not v or v["rate"] is None else f"{v['rate']:.1f} ({v['success']}/{v['episodes']})")
        lines.append(f"| {c} | " + " | ".join(cells) + " |")
    return "\n".join(lines)
