"""The seed paper's published results, and a run's success beside them.

Source of the figures: "Affordance-Guided and Self-Consistent MLLMs for Task Planning in
Instruction-Following Manipulation", Table "Experiment results" (success %, GPT-4o as the model,
the original IsaacGym scene, QuARC v1: 30 tasks per category), as transcribed in the project's
facts page (``docs/QUARC.md`` of the shared material). Their "Average" is the mean over the
paper's 150 tasks (each category weighs the same).

:data:`PRESETS` holds ``quarc eval --preset paper``: the paper's five planners on ``quarc-v1``
with its settings (GPT-4o, temperature 0, at most 5 replans as in the original release, the
1920x1080 camera image, success within the reference + 3 steps).
"""

from __future__ import annotations

from pathlib import Path

from quarc.eval.table import cell_text
from quarc.tasks.fetched import QUARC_V1, identify
from quarc.tasks.model import TABLE_ORDER
from quarc.tasks.sources import SUITES
from quarc.world.worlds import world_label

PAPER_MODEL = "GPT-4o"
PAPER_WORLD = "IsaacGym"
SOURCE = ("the seed paper's Table \"Experiment results\" (Affordance-Guided and Self-Consistent MLLMs for Task "
          "Planning in Instruction-Following Manipulation)")

#: The project's planner -> the paper's name for it, in the paper's column order.
PLANNERS = {
    "naive-llm": "Naive LLM",
    "naive-mllm": "Naive MLLM",
    "cot": "CoT (ViLa)",
    "cot-sc": "CoT+SC",
    "cot-sc-sa": "CoT+SC+SA",
}

_ROWS = ("Semantic Reasoning", "Quantity Estimation", "Relative Positioning", "Reachability Analysis",
         "Collision Avoidance", "Average")
_COLUMNS = {  # category -> the paper's success % of each planner, in PLANNERS order
    "Semantic Reasoning": (86.7, 26.7, 100.0, 100.0, 100.0),
    "Quantity Estimation": (20.0, 20.0, 46.7, 73.3, 76.7),
    "Relative Positioning": (20.0, 6.6, 36.7, 63.3, 63.3),
    "Reachability Analysis": (0.0, 0.0, 0.0, 0.0, 76.7),
    "Collision Avoidance": (0.0, 0.0, 0.0, 0.0, 66.7),
    "Average": (25.3, 10.7, 36.7, 47.3, 76.7),
}
#: planner -> category (the paper's title, or "Average") -> success %.
FIGURES: dict[str, dict[str, float]] = {
    p: {c: _COLUMNS[c][i] for c in _ROWS} for i, p in enumerate(PLANNERS)
}

#: Named sets of eval settings (``quarc eval --preset NAME``).
PRESETS: dict[str, dict] = {
    "paper": {
        "tasks": QUARC_V1.name,
        "planners": list(PLANNERS),
        "model": "gpt-4o",
        "temperature": 0.0,
        "max_replans": 5,
        "image_size": (1920, 1080),
        "extra_steps": 3,
    },
}

NOTE = (f"The paper's figures are {PAPER_MODEL} in {PAPER_WORLD} (its original scene), over 30 tasks per category; "
        "this run's are its own model in its own world, over the episodes it counts (k/n). "
        "Difference: this run minus the paper, in percentage points (for the average, only when the planner ran "
        "in all five categories).")


def is_v1_source(tasks: str) -> bool:
    """Whether the task source ``tasks`` (as a run's configuration names it) is QuARC v1: the
    fetched ``quarc-v1``, or a folder or file holding only the original files (by their digests)."""
    if tasks == QUARC_V1.name:
        return True
    if tasks in SUITES:
        return False
    return identify(Path(tasks)) is QUARC_V1


def v1_problem(tasks: str, planners) -> str | None:
    """Why a run on ``tasks`` with results for ``planners`` cannot be put beside the paper; ``None`` when it can."""
    if not is_v1_source(tasks):
        return (f"the run is on {tasks!r}, not QuARC v1 (--tasks {QUARC_V1.name}, or a folder holding only "
                "its original files): the paper's figures are of v1")
    if not any(p in PLANNERS for p in planners):
        return (f"the run has none of the paper's planners ({', '.join(PLANNERS)}): it ran {', '.join(planners) or 'none'}")
    return None


def comparison(table: dict, rows) -> list[dict]:
    """One entry per category the run has (then ``Average``) and paper planner of ``table``
    (:func:`quarc.eval.table.success_table`): this run's entry and model, the paper's figure and
    model, and the difference in percentage points. The difference is ``None`` where the run has
    no scored episode, and for the average of a planner that was not run in all five categories
    (the paper's average is over all of them)."""
    models: dict[str, list[str]] = {}
    for r in rows:
        if r.get("planner") in PLANNERS and not r.get("invalid"):
            m = r.get("model") or "none"
            if m not in models.setdefault(r["planner"], []):
                models[r["planner"]].append(m)
    out = []
    ours = [p for p in PLANNERS if p in table]
    cats = [c.title for c in TABLE_ORDER if any(c.title in table[p] for p in ours)]
    for cat in cats + ["Average"]:
        for p in ours:
            entry = table[p].get(cat)
            paper = FIGURES[p][cat]
            n = (entry or {}).get("episodes") or 0
            whole = cat != "Average" or all((table[p].get(c.title) or {}).get("episodes") for c in TABLE_ORDER)
            rate = 100.0 * entry["success"] / n if n and whole else None
            out.append({"category": cat, "planner": p, "paper_planner": PLANNERS[p], "run": entry,
                        "model": ", ".join(models.get(p, [])) or "-", "paper": paper, "paper_model": PAPER_MODEL,
                        "difference": None if rate is None else round(rate - paper, 1)})
    return out


def diff_text(d) -> str:
    """A difference in percentage points: ``+13.3``, ``-`` when there is none."""
    return "-" if d is None else f"{d:+.1f}"


def where(tasks, sim, physics) -> str:
    """What a run ran on, for the note above the table."""
    return f"tasks {tasks}, world {world_label(sim, physics)}"


def markdown(entries: list[dict], run: str) -> str:
    """The side-by-side table as Markdown; ``run``: :func:`where` of the run."""
    lines = ["", f"Beside the paper ({SOURCE}; this run: {run}). {NOTE}", "",
             "| category | planner | this run | model | paper | paper's model | difference |",
             "|---|---|---|---|---|---|---|"]
    for e in entries:
        lines.append(f"| {e['category']} | {e['paper_planner']} ({e['planner']}) | {cell_text(e['run'])} | {e['model']} "
                     f"| {e['paper']:.1f} | {e['paper_model']} | {diff_text(e['difference'])} |")
    return "\n".join(lines)
