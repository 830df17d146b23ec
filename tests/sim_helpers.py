"""Shared helpers of the simulation tests."""

from __future__ import annotations

from quarc.eval.replay import replay, result_row


def without_pull(answer):
    a = list(answer)
    i = a.index("pull_bowl_closer")
    return a[: i - 1] + a[i + 1:]


def run(task, plan, physics="fast"):
    ep, notes = replay(task, list(plan), sim="mujoco", physics=physics)
    return result_row(ep, notes)


def sample(ts, per_category=3):
    out = []
    for cat in ("general_easy", "amount_ambiguity", "distance", "spatial_relationship", "obstacles"):
        tasks = [t for t in ts.tasks if t.category.key == cat]
        step = max(1, len(tasks) // per_category)
        out += tasks[::step][:per_category]
    return out
