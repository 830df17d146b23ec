"""What a finished (or resumed) run writes beside its results: summary, table, plots, report."""

from __future__ import annotations

import json
from pathlib import Path

from quarc.errors import QuarcError
from quarc.eval import efficiency as F, paper
from quarc.eval.plots import plot_all
from quarc.eval.report import write_report
from quarc.eval.results import invalid_tasks, write_json_atomic
from quarc.eval import variant_scores as R
from quarc.files import write_atomic
from quarc.planners.stats import total_cost
from quarc.eval.robustness import by_perturbation, recovery
from quarc.eval.table import constraint_table, markdown, robustness_markdown, success_table


def summarise(rows, planners) -> dict:
    table = success_table(rows, planners)
    per = {}
    for p in planners:
        eps = [r for r in rows if r["planner"] == p]
        steps = sum(r["steps"] for r in eps) or 1
        per[p] = {
            "episodes": len(eps), "success": sum(bool(r["success"]) for r in eps),
            "model_calls": sum(r["model_calls"] for r in eps), "tokens": sum(r["tokens"] for r in eps),
            "calls_per_step": round(sum(r["model_calls"] for r in eps) / steps, 3),
            "cost_usd": total_cost((r.get("cost_usd"), r["model_calls"]) for r in eps),
            "discrepancies": sum(r.get("discrepancies", 0) for r in eps),
            "replans": sum(r.get("replans", 0) for r in eps),
            "infeasible_executed": sum(r.get("infeasible_executed", 0) for r in eps),
            "errors": sum(1 for r in eps if r.get("error")),
            "scored": sum(1 for r in eps if not r.get("error")),
            "wall_s": round(sum(r.get("wall_s", 0.0) for r in eps), 2),
            "unsolvable": sum(1 for r in eps if r.get("unsolvable_from")),
        }
    out = {"table": table, "planners": per, "episodes": len(rows)}
    out["efficiency"] = F.efficiency_table(rows, planners)
    unsolvable = F.unsolvable_list(rows)
    if unsolvable:  # episodes after whose step no plan reached the goal (quarc.eval.noreturn)
        out["unsolvable"] = unsolvable
    by_constraint = constraint_table(rows, planners)
    if by_constraint:  # tagged tasks only (quarc-plus); v1 and quarc summaries stay as they were
        out["constraints"] = by_constraint
    rec = recovery(rows)
    if rec:  # runs with --faults only: episodes with at least one fault that still succeeded
        out["recovery"] = rec
    pert = by_perturbation(rows)
    if pert:  # runs with --perturb only: success with and without a perturbed object list
        out["perturbation"] = pert
    return out


def variant_count(cfg) -> int:
    """The variants per task of run ``cfg``: phrasings times layouts."""
    return max(1, getattr(cfg, "paraphrases", 0) or 1) * max(1, getattr(cfg, "jitter", 0) or 1)


def write_outputs(cfg, rows, out: Path, log=print, compare_paper: bool = False) -> dict:
    """Write summary.json, table.md, the plots and report.html of run ``cfg``. With
    ``compare_paper`` (or a run of ``--preset paper``) the table beside the paper's figures is
    added (``"paper"`` in the summary); ``compare_paper`` on a run that cannot be compared raises
    :class:`QuarcError` before anything is written."""
    planners = [p for p in cfg.planners if any(r["planner"] == p for r in rows)]
    summary = summarise(rows, planners)
    if compare_paper or getattr(cfg, "preset", None) == "paper":
        why = paper.v1_problem(cfg.tasks, planners)
        if why and compare_paper:
            raise QuarcError(f"--compare-paper: {why}")
        if why:
            log(f"warning: no table beside the paper: {why}")
        else:
            summary["paper"] = paper.comparison(summary["table"], rows)
    variants = R.variant_scores(rows, planners)
    if variants:  # runs with --paraphrases / --jitter only; other summaries stay as they were
        summary["variants"] = {"k": variant_count(cfg), "planners": variants}
    invalid = invalid_tasks(out)
    summary["invalid_tasks"] = len(invalid)
    if invalid:
        shown = ", ".join(str(i.get("id")) for i in invalid[:5]) + (", ..." if len(invalid) > 5 else "")
        log(f"warning: {len(invalid)} task(s) of {cfg.tasks} are invalid, not run and not scored ({shown}); "
            f"the reasons are in {Path(out) / 'invalid_tasks.json'} (or: quarc tasks list --tasks {cfg.tasks})")
    write_json_atomic(out / "summary.json", summary)
    md = markdown(summary["table"], summary.get("constraints")) if planners else "(no episodes)"
    md += robustness_markdown(summary.get("recovery"), summary.get("perturbation")) if planners else ""
    if variants:
        md += "\n" + R.markdown(variants, summary["variants"]["k"])
    if summary.get("paper"):
        md += "\n" + paper.markdown(summary["paper"], paper.where(cfg.tasks, cfg.sim, cfg.physics))
    if planners:
        md += F.efficiency_markdown(summary["efficiency"]) + F.unsolvable_markdown(summary.get("unsolvable", []))
    write_atomic(out / "table.md", md + "\n")
    try:
        summary["plots"] = plot_all(summary["table"], rows, out)
    except ImportError as e:  # matplotlib is an optional extra
        log(f"plots skipped: {e}")
    summary["report"] = str(write_report(out, rows, summary, cfg))
    return summary
