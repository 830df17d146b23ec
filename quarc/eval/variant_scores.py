"""Mean and worst-of-K success over the variants of each task (``quarc eval --paraphrases K`` /
``--jitter N``, :mod:`quarc.tasks.variants`).

The variants of one task (same planner, same seed) form a group: its **mean** is the share of its
variants that succeeded, its **worst** is whether every one of them did (the worst of the K
verdicts). Per category, per constraint and over all tasks, ``mean`` is the mean of the groups'
means and ``worst`` the share of groups whose every variant succeeded. Episodes that ended in an
error are no score: a group counts only its scored variants and says how many it lacks
(``missing``); rows of tasks that are no variant are not in these tables.
"""

from __future__ import annotations

from collections import defaultdict

from quarc.tasks.model import CONSTRAINTS, TABLE_ORDER


def _pct(x: float | None) -> float | None:
    return None if x is None else round(100.0 * x, 1)


def _agg(groups: list[dict]) -> dict:
    scored = [g for g in groups if g["k"]]
    n = len(scored)
    return {"tasks": n, "mean": _pct(sum(g["mean"] for g in scored) / n) if n else None,
            "worst": _pct(sum(g["worst"] for g in scored) / n) if n else None,
            "missing": sum(g["missing"] for g in groups)}


def variant_scores(rows, planners=None) -> dict:
    """``{planner: {"tasks": [group, ...], "categories": {title: agg, "Average": agg},
    "constraints": {tag: agg, "All tagged": agg}}}`` over the rows of variants; ``{}`` when no row
    is one. A group: ``task`` (the task varied), ``seed``, ``category``, ``constraints``, ``k``
    (scored variants), ``success``, ``mean`` (0..1), ``worst`` (bool), ``missing`` (errored)."""
    acc: dict = defaultdict(dict)
    for r in rows:
        if r.get("invalid") or not r.get("variant_of"):
            continue
        key = (r["variant_of"], r["seed"])
        g = acc[r["planner"]].setdefault(key, {"task": r["variant_of"], "seed": r["seed"], "category": r["category"],
                                               "constraints": list(r.get("constraints") or []), "k": 0, "success": 0,
                                               "missing": 0})
        if r.get("error"):
            g["missing"] += 1
        else:
            g["k"] += 1
            g["success"] += bool(r["success"])
    out = {}
    for p in planners or sorted(acc):
        groups = sorted(acc.get(p, {}).values(), key=lambda g: (g["task"], g["seed"]))
        for g in groups:
            g["mean"] = g["success"] / g["k"] if g["k"] else None
            g["worst"] = bool(g["k"]) and g["success"] == g["k"]
        cats = {c.title: _agg([g for g in groups if g["category"] == c.title])
                for c in TABLE_ORDER if any(g["category"] == c.title for g in groups)}
        cats["Average"] = _agg(groups)
        entry = {"tasks": groups, "categories": cats}
        tagged = [g for g in groups if g["constraints"]]
        if tagged:
            cons = {c: _agg([g for g in tagged if c in g["constraints"]])
                    for c in CONSTRAINTS if any(c in g["constraints"] for g in tagged)}
            cons["All tagged"] = _agg(tagged)
            entry["constraints"] = cons
        out[p] = entry
    return out if any(v["tasks"] for v in out.values()) else {}


def cell(v: dict | None) -> str:
    """``83.3 / 66.7 (30)``: mean / worst-of-K success % (tasks); ``-`` when nothing was scored."""
    if not v or not v["tasks"]:
        return "-"
    text = f"{v['mean']:.1f} / {v['worst']:.1f} ({v['tasks']})"
    return text + (f" ({v['missing']} errors)" if v["missing"] else "")


def _rows(table: dict, part: str) -> list[str]:
    keys: list[str] = []
    for v in table.values():
        keys += [k for k in v.get(part, {}) if k not in keys]
    return keys


def markdown(table: dict, k: int) -> str:
    """The robustness tables as Markdown (by category, then by constraint for tagged tasks)."""
    planners = list(table)
    lines = ["", f"Robustness over {k} variants per task: mean / worst-of-{k} success % (tasks):", "",
             "| category | " + " | ".join(planners) + " |", "|---|" + "---|" * len(planners)]
    for c in _rows(table, "categories"):
        lines.append(f"| {c} | " + " | ".join(cell(table[p]["categories"].get(c)) for p in planners) + " |")
    if any("constraints" in v for v in table.values()):
        lines += ["", "| constraint | " + " | ".join(planners) + " |", "|---|" + "---|" * len(planners)]
        for c in _rows(table, "constraints"):
            lines.append(f"| {c} | " + " | ".join(cell(table[p].get("constraints", {}).get(c)) for p in planners) + " |")
    return "\n".join(lines)
