"""The plugin as a user meets it: installed, found by name, run by ``quarc eval`` on one task."""

from __future__ import annotations

import json
import subprocess
import sys
from importlib import metadata

import pytest

from quarc.planners import registry

from quarc_random_feasible import RandomFeasiblePlanner


def test_the_entry_point_is_installed_and_names_the_class():
    eps = [ep for ep in metadata.entry_points(group="quarc.planners") if ep.name == "random-feasible"]
    assert eps, "pip install -e examples/random-feasible-planner"
    assert eps[0].value == "quarc_random_feasible:RandomFeasiblePlanner"
    assert registry.factory("random-feasible") is RandomFeasiblePlanner
    assert not registry.needs_model("random-feasible")


def test_options_are_checked_by_quarc():
    from quarc.errors import QuarcError

    assert registry.create("random-feasible", seed=3).seed == 3
    with pytest.raises(QuarcError, match="did you mean 'seed'"):
        registry.create("random-feasible", sed=3)
    for bad in ("3", -1, 1.5, True):
        with pytest.raises(QuarcError, match="seed"):
            registry.create("random-feasible", seed=bad)


def test_quarc_eval_runs_it_and_records_a_verdict_per_task(tmp_path):
    out = tmp_path / "run"
    proc = subprocess.run([sys.executable, "-m", "quarc", "eval", "--planner", "random-feasible", "--tasks", "quarc",
                           "--limit", "1", "--sim", "symbolic", "--out", str(out), "--quiet"],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr  # eval exits 0 whatever the verdicts, 1 on errors
    rows = [json.loads(line) for line in (out / "results.jsonl").read_text().splitlines()]
    assert sorted(r["task"].split("/")[0] for r in rows) == sorted(
        ["general_easy", "amount_ambiguity", "distance", "spatial_relationship", "obstacles"])
    for row in rows:
        assert row["planner"] == "random-feasible"
        assert isinstance(row["success"], bool) and not row.get("error")
        assert row["model"] is None  # a model-free planner names no model
        assert 1 <= row["steps"]
    assert "random-feasible" in (out / "table.md").read_text()
    # Every executed skill was one the affordance check accepted, chosen among those it recorded.
    for row in rows:
        trace = json.loads((out / row["trace"]).read_text())
        for step in trace["steps"]:
            if step["skill"] != "DONE":
                assert step["outcome"]["feasible"], step
                assert step["skill"] in step["trace"]["feasible"]


def test_the_same_seed_gives_the_same_plans(tmp_path):
    plans = []
    for name in ("a", "b"):
        out = tmp_path / name
        subprocess.run([sys.executable, "-m", "quarc", "eval", "--planner", "random-feasible", "--tasks", "quarc",
                        "--task", "distance/1", "--sim", "symbolic", "--out", str(out), "--quiet"],
                       check=True, capture_output=True, timeout=300)
        plans.append([json.loads(x)["plan"] for x in (out / "results.jsonl").read_text().splitlines()])
    assert plans[0] == plans[1] and plans[0][0]
