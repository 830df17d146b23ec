"""``make demo``: the whole loop offline, on the built-in suite, with no key and no network."""

from __future__ import annotations

import json
import time
from pathlib import Path

from quarc.eval.episode import run_episode
from quarc.eval.replay import replay, result_row
from quarc.eval.table import markdown, success_table
from quarc.planners import create
from quarc.tasks import load_tasks

#: Plans a person would call wrong, on built-in tasks, to show the judge's reasons.
_WRONG = {
    "distance/1": "scoop the far bowl without pulling it closer",
    "obstacles/1": "grasp the spoon past the bowl that blocks the holder",
    "amount_ambiguity/1": "take from the less full bowl",
}


def run_demo(out: str | Path = "runs/demo", planners=("reference", "oracle")) -> int:
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    ts = load_tasks("quarc")
    print(f"quarc demo: {len(ts)} tasks of the built-in suite, symbolic world, planners: {', '.join(planners)}\n")
    rows = []
    t0 = time.perf_counter()
    with (out / "results.jsonl").open("w") as f:
        for name in planners:
            planner = create(name)
            for task in ts:
                ep = run_episode(task, planner)
                row = ep.to_dict()
                rows.append(row)
                f.write(json.dumps(row) + "\n")
    wall = time.perf_counter() - t0
    table = success_table(rows, list(planners))
    md = markdown(table)
    (out / "table.md").write_text(md + "\n")
    print(md)
    for name in planners:
        eps = [r for r in rows if r["planner"] == name]
        steps = sum(r["steps"] for r in eps) / len(eps)
        ref = sum(r["reference_steps"] for r in eps) / len(eps)
        print(f"\n{name}: {sum(r['success'] for r in eps)}/{len(eps)} succeeded, {steps:.1f} steps per task "
              f"(reference {ref:.1f})")
    print(f"\n{len(rows)} episodes in {wall:.1f} s")

    print("\nThe judge on plans a person would call wrong:")
    for tid, what in _WRONG.items():
        task = ts.get(tid)
        plan = _wrong_plan(task)
        ep, notes = replay(task, plan)
        r = result_row(ep, notes)
        print(f"- {tid} ({what}): {'success' if r['success'] else 'failure'}")
        for reason in r["reasons"]:
            print(f"    {reason}")
    print(f"\nresults: {out / 'results.jsonl'}\ntable:   {out / 'table.md'}")
    return 0


def _wrong_plan(task) -> list[str]:
    """The category's typical mistake on ``task``: skip the pull, or use the other source bowl."""
    ans = list(task.answer)
    if "pull_bowl_closer" in ans:
        i = ans.index("pull_bowl_closer")
        return ans[: i - 1] + ans[i + 1:]
    src = next(a for a in ans if a.startswith("move_to_"))
    other = next(b.color for b in task.bowls if b.toppings and f"move_to_{b.color}_bowl" != src)
    return [a.replace(src, f"move_to_{other}_bowl") for a in ans]
