"""PNG plots of a run: success per category and planner, model calls per step."""

from __future__ import annotations

import io
from pathlib import Path

from quarc.files import write_atomic

from quarc.tasks.model import TABLE_ORDER


def plot_all(table: dict, rows, out: Path) -> list[str]:
    """The plots' file names (none for a run with no planner's episode: nothing to draw)."""
    planners = list(table)
    if not planners:
        return []
    import matplotlib  # heavy, and an extra: only when a run writes its plots

    matplotlib.use("Agg")
    # planner names are labels as they are written: "$x$" is no formula, "_x" is no hidden artist
    with matplotlib.rc_context({"text.parse_math": False}):
        return _plot(planners, table, rows, out)


def _plot(planners, table, rows, out: Path) -> list[str]:
    import matplotlib.pyplot as plt  # after choosing the Agg backend (plot_all)

    written = []
    cats = [c.title for c in TABLE_ORDER] + ["Average"]
    fig, ax = plt.subplots(figsize=(11, 4.5), dpi=100)
    width = 0.8 / max(1, len(planners))
    for i, p in enumerate(planners):
        vals = [(table[p].get(c) or {}).get("rate") or 0.0 for c in cats]
        ax.bar([k + i * width for k in range(len(cats))], vals, width, label=" " + p if p.startswith("_") else p)
    ax.set_xticks([k + width * (len(planners) - 1) / 2 for k in range(len(cats))])
    ax.set_xticklabels([c.replace(" ", "\n") for c in cats], fontsize=9)
    ax.set_ylabel("success (%)")
    ax.set_ylim(0, 100)
    ax.legend(fontsize=9, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)  # beside, not on, the bars
    ax.set_title("Success per category")
    fig.tight_layout()
    _save(fig, out / "success_by_category.png")
    plt.close(fig)
    written.append("success_by_category.png")

    if not any(r.get("model_calls") for r in rows):  # model-free planners only: no empty plot
        return written
    fig, ax = plt.subplots(figsize=(6, 4), dpi=100)
    per = []
    for p in planners:
        eps = [r for r in rows if r["planner"] == p]
        steps = sum(r["steps"] for r in eps)
        per.append(sum(r["model_calls"] for r in eps) / steps if steps else 0.0)
    ax.bar(planners, per, color="tab:orange")
    ax.set_ylabel("model calls per step")
    ax.set_title("Model calls per executed step")
    for k, v in enumerate(per):
        ax.text(k, v, f"{v:.2f}", ha="center", va="bottom", fontsize=8)
    plt.setp(ax.get_xticklabels(), rotation=20, fontsize=8)
    fig.tight_layout()
    _save(fig, out / "calls_per_step.png")
    plt.close(fig)
    written.append("calls_per_step.png")
    return written


def _save(fig, path: Path) -> None:
    """The figure as a PNG, written whole or not at all."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    write_atomic(path, buf.getvalue())
