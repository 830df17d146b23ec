"""What the pages of a run show, in words: its marks, its model, every table of the report
(computed by the same eval functions that write ``summary.json``), the episode list sorted and
paged, and one episode's steps prepared for the stepper. The web app and the static export
(``report.html``) build their pages' contexts here, from a run's rows, configuration and traces.

Nothing here computes a score of its own: the tables come from :func:`quarc.eval.summary.summarise`,
:func:`quarc.eval.variant_scores.variant_scores`, :func:`quarc.eval.efficiency.efficiency_table`
and :func:`quarc.eval.paper.comparison`, as ``summary.json``'s do.
"""

from __future__ import annotations

import json

from quarc.eval import efficiency as F, paper, variant_scores as V
from quarc.eval.noreturn import unsolvable_text
from quarc.eval.results import EpisodeKey
from quarc.eval.rows import outcome, score
from quarc.eval.table import constraint_order
from quarc.tasks.model import TABLE_ORDER
from quarc.planners.registry import needs_model
from quarc.world.worlds import world_label

__all__ = ["unsolvable_text"]  # a helper of the templates, from quarc.eval.noreturn

#: The success table's rows, in the paper's order.
CATEGORIES = [c.title for c in TABLE_ORDER]
#: Episodes per page of a run's episode list (a 1,350-episode run paints in well under a second).
PAGE_SIZE = 100
#: Columns the episode list sorts by: name -> key of a row.
SORTS = {
    "task": lambda r: (str(r["task"]), r["seed"]),
    "category": lambda r: (_cat_index(r), str(r["task"]), r["seed"]),
    "planner": lambda r: (str(r["planner"]), _cat_index(r), str(r["task"]), r["seed"]),
    "seed": lambda r: (r["seed"], str(r["task"])),
    "verdict": lambda r: (bool(r.get("success")), _cat_index(r), str(r["task"])),
    "steps": lambda r: (r.get("steps") or 0, str(r["task"])),
    "calls": lambda r: (r.get("model_calls") or 0, str(r["task"])),
}


def _cat_index(r: dict) -> int:
    c = r.get("category")
    return CATEGORIES.index(c) if c in CATEGORIES else len(CATEGORIES)


def _rate(v) -> str:
    return f"{v * 100:g}%" if isinstance(v, (int, float)) and 0 <= v <= 1 else str(v)


def marks(config: dict) -> list[dict]:
    """What makes a run other than plain episodes: faults, perturbations, paraphrases, jitter."""
    out = []
    faults = config.get("faults") or {}
    if isinstance(faults, dict) and faults:
        out.append({"kind": "faults", "text": "faults " + ", ".join(f"{k} {_rate(v)}" for k, v in faults.items())})
    perturb = config.get("perturb") or {}
    if isinstance(perturb, dict) and perturb:
        out.append({"kind": "perturb",
                    "text": "perturbed object lists " + ", ".join(f"{k} {_rate(v)}" for k, v in perturb.items())})
    for key, word in (("paraphrases", "phrasings"), ("jitter", "layouts")):  # the task's own among them
        n = config.get(key)
        if isinstance(n, int) and n > 1:
            out.append({"kind": key, "text": f"{n} {word} per task"})
    return out


def _needs_model(planner: str) -> bool:
    try:
        return needs_model(planner)
    except Exception:  # a plugin's planner that is not installed here: it may use one
        return True


def model_of(config: dict, rows: list[dict], planners: list[str]) -> str:
    """The model the run's planners use, ``-`` when none does. Before the first row (a run killed
    early) it is the one ``config.json`` names, if a planner of the run needs a model."""
    if rows:
        names = sorted({str(r["model"]) for r in rows if r.get("model")})
        if names:
            return ", ".join(names)
        if all(not _needs_model(p) for p in planners):
            return "-"
    named = config.get("model")
    return str(named) if named and any(_needs_model(p) for p in planners) else "-"


def planner_model(planner: str, rows: list[dict], config: dict) -> str:
    names = sorted({str(r["model"]) for r in rows if r["planner"] == planner and r.get("model")})
    if names:
        return ", ".join(names)
    return str(config.get("model")) if _needs_model(planner) and config.get("model") else "-"


def variant_count(config: dict) -> int:
    def n(key):
        v = config.get(key)
        return v if isinstance(v, int) and v > 0 else 1

    return n("paraphrases") * n("jitter")


def tables(rows: list[dict], planners: list[str], config: dict, beside_paper: bool = False) -> dict:
    """Every table of the report for ``rows``: what :func:`summarise`, :func:`variant_scores` and
    :func:`efficiency_table` give, and with ``beside_paper`` the table beside the paper's figures
    (for a run that can be compared: :func:`quarc.eval.paper.v1_problem`)."""
    from quarc.eval.summary import summarise  # when used: summary.py imports the report's writer, which uses these views

    planners = [p for p in planners if any(r["planner"] == p for r in rows)]
    if not planners:
        return {}
    s = summarise(rows, planners)
    out = {"table": s["table"], "planners": s["planners"], "constraints": s.get("constraints"),
           "constraint_rows": constraint_order(s["constraints"]) if s.get("constraints") else [],
           "recovery": s.get("recovery"), "perturbation": s.get("perturbation"),
           "models": {p: planner_model(p, rows, config) for p in planners},
           "efficiency": s.get("efficiency") or {}, "efficiency_columns": F.COLUMNS, "efficiency_cells": F.cells,
           "unsolvable": [dict(u, fid=EpisodeKey.of(u).fid)
                          for u in s.get("unsolvable") or []]}
    variants = V.variant_scores(rows, planners)
    if variants:
        k = variant_count(config)
        out["variants"] = {"k": k, "planners": variants, "cell": V.cell,
                           "categories": V._rows(variants, "categories"),
                           "constraints": V._rows(variants, "constraints")}
    tasks = config.get("tasks")
    if beside_paper and isinstance(tasks, str) and not paper.v1_problem(tasks, planners):
        out["paper"] = {"entries": paper.comparison(s["table"], rows), "note": paper.NOTE, "source": paper.SOURCE,
                        "where": paper.where(tasks, str(config.get("sim", "?")), str(config.get("physics", "?"))),
                        "cell": paper.cell_text, "diff": paper.diff_text}
    return out


def episode_list(rows: list[dict], sort: str | None, desc: bool, page: int, size: int | None = PAGE_SIZE) -> dict:
    """The page ``page`` (1-based) of the episodes, sorted by ``sort`` (default: planner, then the
    success table's category order), ``size`` to a page (None: all on one page)."""
    key = SORTS.get(sort or "planner", SORTS["planner"])
    ordered = sorted(rows, key=key, reverse=desc)
    size = size or max(1, len(ordered))
    pages = max(1, -(-len(ordered) // size))
    page = min(max(1, page), pages)
    shown = [dict(r, fid=EpisodeKey.of(r).fid)
             for r in ordered[(page - 1) * size:page * size]]
    return {"rows": shown, "page": page, "pages": pages, "total": len(ordered), "sort": sort if sort in SORTS else "",
            "desc": desc, "first": (page - 1) * size + 1 if shown else 0,
            "last": (page - 1) * size + len(shown)}


def steps_view(tr: dict) -> list[dict]:
    """Each step of a trace as the stepper shows it."""
    out = []
    struck: dict = {}
    for f in tr.get("injected") or []:
        if isinstance(f, dict):
            struck.setdefault(f.get("step"), []).append(f)
    for s in tr.get("steps") or []:
        o = s.get("outcome") or {}
        t = s.get("trace") or {}
        affordance = [{"skill": a.get("skill"), "feasible": a.get("feasible"),
                       "why": "; ".join(f.get("message", "") for f in a.get("failures") or [])}
                      for a in t.get("affordance") or []]
        record = json.dumps(t, indent=1, default=str) if t.get("source") and not t.get("calls") else None
        out.append({"index": s.get("index"), "skill": s.get("skill"), "image": s.get("image"),
                    "effect": o.get("effect", ""), "has_outcome": bool(o),
                    "infeasible": bool(o) and not o.get("feasible", True),
                    "failures": [f.get("message", "") for f in o.get("failures") or []],
                    "description": t.get("description"),
                    "vote": json.dumps(t["vote"]) if t.get("vote") else None,
                    "discrepancy": json.dumps(t["discrepancy"]) if t.get("discrepancy") else None,
                    "affordance": affordance, "replans": t.get("replans"),
                    "buffer_before": json.dumps(t["buffer_before"]) if t.get("buffer_before") else None,
                    "buffer_after": json.dumps(t["buffer_after"]) if t.get("buffer_after") else None,
                    "feedback": list(t.get("feedback") or []), "policy": t.get("policy"),
                    "calls": list(t.get("calls") or []), "record": record, "source": t.get("source"),
                    "faults": struck.get(s.get("index"), [])})
    return out


def episode_view(tr: dict, row: dict | None = None) -> dict:
    """What an episode page shows of a finished episode's trace (and its result row)."""
    u = (row or {}).get("unsolvable_from") or tr.get("unsolvable_from")
    return {"tr": tr, "live": False, "title": f"{tr.get('task', '')} {tr.get('planner', '')}".strip(),
            "unsolvable_from": u, "unsolvable_unknown": list(tr.get("unsolvable_unknown") or []),
            "steps": steps_view(tr)}


def run_info(rid: str, config: dict, rows: list[dict], planners: list[str], status: str) -> dict:
    """A run's header: its id, tasks, world, planners, model (``-`` when they use none), marks."""
    world = world_label(str(config.get("sim", "?")), config.get("physics"))
    return {"id": rid, "status": status, "tasks": config.get("tasks", "?"), "world": world, "planners": planners,
            "model": model_of(config, rows, planners), "marks": marks(config), "preset": config.get("preset")}


def progress(rows: list[dict], total: int | None) -> dict:
    """How far a finished (or stopped) run came: done, left, success over the scored episodes
    (errors apart: they are no failures and no score)."""
    sc = score(rows)
    return {"done": len(rows), "total": total, "left": None if total is None else max(0, total - len(rows)),
            "success": sc["success"], "scored": sc["scored"], "errors": sc["errors"], "rate": sc["rate"],
            "elapsed_s": None, "eta_s": None, "running": 0}


def planners_of(config: dict, rows: list[dict]) -> list[str]:
    """The run's planners: those its configuration names, then any other its rows name."""
    named = [p for p in config.get("planners") or [] if isinstance(p, str)]
    return named + sorted({r["planner"] for r in rows if isinstance(r.get("planner"), str)} - set(named))


def verdict_span(row: dict):
    """A row's verdict as the pages show it: an error is an error, never a failure."""
    from markupsafe import Markup  # Jinja2's (the templates' dependency), loaded only when a page renders

    kind = outcome(row)
    return Markup('<span class="{}">{}</span>').format({"success": "ok", "failure": "fail", "error": "error"}[kind], kind)


def fmt_seconds(s: float | None) -> str:
    if s is None:
        return "--"
    s = int(round(s))
    return f"{s // 3600}h{s // 60 % 60:02d}m" if s >= 3600 else f"{s // 60}m{s % 60:02d}s"
