"""What ``--faults`` and ``--perturb`` add to an episode and to its row (nothing when off).

:func:`robustness` gives :func:`~quarc.eval.episode.run_episode` the episode's
:class:`~quarc.world.faults.FaultPlan` and the object list a perturbed detector reports;
:func:`robustness_fields` the row's ``faults`` and ``injected`` (with faults on), ``perturb``
and ``perturbed`` (with perturbations on). Rows of runs without them are exactly as before.
"""

from __future__ import annotations

from quarc.eval.table import success_table
from quarc.world.faults import FaultPlan
from quarc.world.perception import perceive


def robustness(cfg, task, seed: int) -> dict:
    """Keyword arguments of ``run_episode`` (or of an :class:`~quarc.eval.episode.EpisodeLoop`) for
    ``task`` with ``seed`` under ``cfg``: anything with the run's ``faults`` and ``perturb``
    (name -> rate), a run's configuration or the gym env."""
    out: dict = {}
    if cfg.faults:
        out["faults"] = FaultPlan(dict(cfg.faults), seed, task.id)
    if cfg.perturb:
        out["objects"], out["perturbed"] = perceive(task, dict(cfg.perturb), seed)
    return out


def robustness_fields(cfg, ep) -> dict:
    out: dict = {}
    if cfg.faults:
        out["faults"] = dict(cfg.faults)
        out["injected"] = list(ep.injected or [])
    if cfg.perturb:
        out["perturb"] = dict(cfg.perturb)
        out["perturbed"] = list(ep.perturbed or [])
    return out


def recovery(rows) -> dict:
    """Per planner and category: episodes in which at least one fault struck, and how many of
    them still succeeded (``{planner: {category: entry, "Average": entry}}``, entries as in
    :func:`quarc.eval.table.success_table`); empty when no row ran with faults."""
    struck = [r for r in rows if r.get("injected")]
    if not any("injected" in r for r in rows):
        return {}
    return success_table(struck, sorted({r["planner"] for r in rows if "injected" in r}))


def by_perturbation(rows) -> dict:
    """Success with and without a perturbed object list: ``{planner: {"perturbed": entry,
    "clean": entry}}``; empty when no row ran with perturbations."""
    runs = [r for r in rows if "perturbed" in r]
    if not runs:
        return {}
    split = [dict(r, category="perturbed" if r["perturbed"] else "clean") for r in runs]
    table = success_table(split, sorted({r["planner"] for r in runs}))
    for t in table.values():
        del t["Average"]
    return table
