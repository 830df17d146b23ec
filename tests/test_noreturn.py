"""The point of no return (quarc.eval.noreturn) and efficiency beside success (quarc.eval.efficiency)."""

from __future__ import annotations

import json

import pytest

from quarc.apps.cli import main
from quarc.eval import efficiency as F
from quarc.eval.episode import EpisodeLoop
from quarc.eval.noreturn import NoReturn, unsolvable_text
from quarc.eval.replay import replay, result_row
from quarc.eval.rows import check_row, parse_row
from quarc.eval.summary import summarise, write_outputs
from quarc.planners.oracle import dead_end
from quarc.suites import load_tasks
from quarc.world.goal import goal_for
from quarc.world.layout import DEFAULT_LAYOUT as L
from quarc.world.state import initial_state


def _tasks(src):
    ts = load_tasks(src)
    return list(getattr(ts, "tasks", ts))


@pytest.fixture(scope="module")
def plus():
    return _tasks("quarc-plus")


def _deadlock(tasks):
    """(task, empty bowl, far source) of a task whose far source must be pulled to the staging
    spot, with an empty bowl the goal does not use that can be pulled there first."""
    for t in tasks:
        a = list(t.answer)
        if "reach" not in (t.constraints or ()) or "pull_bowl_closer" not in a:
            continue
        far = a[a.index("pull_bowl_closer") - 1][len("move_to_"):-len("_bowl")]
        g = goal_for(t)
        used = {k[0] for k, _ in g.scoops} | {k[1] for k, _ in g.scoops} | {g.dumbwaiter}
        if far not in {k[0] for k, _ in g.scoops}:
            continue
        for b in initial_state(t).bowls:
            if (not b.has_food and b.color not in used and L.reachable("pull_bowl_closer", b.x, b.y)
                    and L.staging_distance(b.x, b.y) >= L.staging_clearance):
                return t, b.color, far
    raise AssertionError("no QuARC+ task with a far source and a spare empty bowl")


def test_the_deadlock_of_the_issue_is_unsolvable_from_the_first_pull(plus):
    t, empty, far = _deadlock(plus)
    plan = [f"move_to_{empty}_bowl", "pull_bowl_closer", f"move_to_{far}_bowl", "pull_bowl_closer", "DONE"]
    ep, notes = replay(t, plan)
    row = result_row(ep, notes)
    assert row["unsolvable_from"] == {"step": 2, "skill": "pull_bowl_closer", "bowl": empty}
    assert "unsolvable_unknown" not in row
    assert unsolvable_text(row["unsolvable_from"]) == f"unsolvable after step 2: pull_bowl_closer at the {empty} bowl"
    check_row(row, "replay")


def test_replay_json_rows_carry_it(plus, tmp_path, capsys):
    t, empty, far = _deadlock(plus)
    plans = tmp_path / "plans.jsonl"
    plans.write_text(json.dumps({"task": t.id, "plan": [f"move_to_{empty}_bowl", "pull_bowl_closer",
                                                         f"move_to_{far}_bowl", "pull_bowl_closer"]}) + "\n"
                     + json.dumps({"task": t.id, "plan": list(t.answer)}) + "\n")
    assert main(["replay", "--tasks", "quarc-plus", "--plans", str(plans), "--sim", "symbolic", "--json", "-"]) == 0
    rows = [parse_row(line, "replay") for line in capsys.readouterr().out.splitlines() if line.strip()]
    assert rows[0]["unsolvable_from"]["step"] == 2 and rows[0]["unsolvable_from"]["bowl"] == empty
    assert rows[1]["success"] and "unsolvable_from" not in rows[1]


def _run(task, plan, **kw):
    steps = [s for s in plan if s != "DONE"]
    loop = EpisodeLoop(task, step_limit=len(steps) + 1, **kw)
    for s in steps:
        loop.record(s)
    loop.record("DONE")
    return loop, loop.finish("hand")


def _task(tasks, pred):
    return next(t for t in tasks if pred(t))


@pytest.fixture(scope="module")
def builtin_tasks():
    return _tasks("quarc")


def test_hand_made_plans(builtin_tasks):
    far = _task(builtin_tasks, lambda t: "pull_bowl_closer" in t.answer and not any("dumbwaiter" in s for s in t.answer))
    a = list(far.answer)
    # the reference stays solvable throughout
    loop, ep = _run(far, a)
    assert ep.verdict.success and ep.reachability == {}
    # a flick of the far bowl spills food: no plan succeeds after it
    f = a[a.index("pull_bowl_closer") - 1]
    loop, ep = _run(far, ["grasp_spoon", f, "scoop", "put_spoon_back", *a])
    assert ep.reachability["unsolvable_from"] == {"step": 3, "skill": "scoop", "bowl": f[8:-5]}
    # opening the door in a task that does not need it: unsolvable at once
    loop, ep = _run(far, ["open_dumbwaiter", *a])
    assert ep.reachability["unsolvable_from"] == {"step": 1, "skill": "open_dumbwaiter", "bowl": None}
    # a detour that costs steps but leaves the goal reachable within the allowance
    other = next(c for c in far.colors if f"move_to_{c}_bowl" != a[0])
    loop, ep = _run(far, [f"move_to_{other}_bowl", *a])
    assert ep.verdict.success and "unsolvable_from" not in ep.reachability
    # wasting every step of the allowance: unsolvable when too few steps are left
    limit = far.reference_steps + loop.extra_steps
    idle = [f"move_to_{c}_bowl" for c in far.colors] * limit
    loop, ep = _run(far, idle[:limit])
    u = ep.reachability["unsolvable_from"]
    assert 1 < u["step"] < limit and not ep.verdict.success


def test_food_from_a_bowl_the_goal_does_not_use_can_go_back(builtin_tasks):
    """The oracle prunes a spoonful from a bowl the goal does not draw from; the point of no
    return must not: the food can go back into its own bowl."""
    for t in builtin_tasks:
        g = goal_for(t)
        s0 = initial_state(t)
        sources = {k[0] for k, _ in g.scoops}
        spare = [b.color for b in s0.bowls if b.has_food and b.color not in sources
                 and L.reachable("scoop", b.x, b.y)]
        if spare and not any(L.blocks_holder(b.x, b.y) for b in s0.bowls):
            break
    else:
        raise AssertionError("no task with a spare bowl of food in reach")
    c = spare[0]
    loop = EpisodeLoop(t)
    for s in ["grasp_spoon", f"move_to_{c}_bowl", "scoop"]:
        loop.record(s)
    assert loop.world.state.load.source == c
    assert loop.no_return.unsolvable_from is None and loop.no_return.plan[0] == "drop_food"
    # the oracle's pruning would call this state dead: the check must not use it on the state itself
    assert dead_end(goal_for(t), loop.world.state) and not dead_end(goal_for(t), loop.world.state, prune_load=False)


def test_the_cap_answers_unknown_never_a_guess(plus):
    t, empty, far = _deadlock(plus)
    nr = NoReturn(goal_for(t), t.colors, cap=1)
    loop = EpisodeLoop(t)
    loop.no_return = nr
    for s in [f"move_to_{empty}_bowl", "pull_bowl_closer"]:
        loop.record(s)
    assert nr.unsolvable_from is None and nr.unknown == [1, 2]
    assert nr.to_row() == {"unsolvable_unknown": [1, 2]}


def test_it_can_be_turned_off(builtin_tasks):
    t = builtin_tasks[0]
    loop, ep = _run(t, ["open_dumbwaiter", "DONE"], no_return=False)
    assert ep.reachability == {}


def test_rows_schema_old_rows_read_and_bad_values_refused():
    base = {"task": "a/1", "category": "Reachability", "success": False, "steps": 3, "reference_steps": 5,
            "reasons": ["x"], "plan": ["DONE"]}
    check_row(base, "replay")  # an old row, without the fields
    check_row({**base, "unsolvable_from": {"step": 2, "skill": "pull_bowl_closer", "bowl": "yellow"},
               "unsolvable_unknown": [1]}, "replay")
    for bad in ({"step": 0, "skill": "scoop"}, {"step": 1}, {"step": 1, "skill": "scoop", "where": "x"}):
        with pytest.raises(ValueError):
            check_row({**base, "unsolvable_from": bad}, "replay")


# --- efficiency -----------------------------------------------------------------------------------
def _row(planner, cat, success, steps, ref, calls=0, tokens=0, cost=None, error=None, seed=0, task="t/1", **kw):
    return {"task": task, "category": cat, "planner": planner, "model": None, "seed": seed, "success": success,
            "reasons": [] if success else ["x"], "steps": steps, "reference_steps": ref, "model_calls": calls,
            "tokens": tokens, "cost_usd": cost, "wall_s": 0.0, "trace": None, "plan": ["DONE"], "done": True,
            "error": error, **kw}


HAND_ROWS = [
    _row("a", "Reachability", True, 10, 10, 5, 500, 0.01, task="t/1"),
    _row("a", "Reachability", True, 12, 8, 6, 600, 0.02, task="t/2"),
    _row("a", "Reachability", False, 9, 8, 4, 400, 0.03, task="t/3"),
    _row("a", "Reachability", False, 1, 8, 1, 100, None, error="planner 'a' failed", seed=1, task="t/4"),
    _row("a", "Collision Avoidance", True, 6, 7, 2, 200, 0.005, task="t/5"),
    _row("b", "Reachability", False, 3, 8, unsolvable_from={"step": 2, "skill": "pull_bowl_closer", "bowl": "yellow"}, task="t/6"),
]


def test_efficiency_of_hand_built_rows():
    t = F.efficiency_table(HAND_ROWS, ["a", "b"])
    r = t["a"]["Reachability"]
    # SPL: (10/10 + 8/12 + 0) / 3 scored episodes; the error is left out
    assert r["episodes"] == 3 and r["success"] == 2 and r["errors"] == 1
    assert r["spl"] == round((1 + 8 / 12) / 3, 4) == 0.5556
    assert r["extra_steps"] == 2.0  # (0 + 4) / 2
    assert r["calls_per_success"] == 7.5 and r["tokens_per_success"] == 750.0
    assert r["cost_per_success"] == 0.03  # (0.01 + 0.02 + 0.03) / 2
    c = t["a"]["Collision Avoidance"]
    assert c["spl"] == 1.0 and c["extra_steps"] == -1.0 and c["cost_per_success"] == 0.005
    avg = t["a"]["Average"]
    assert avg["episodes"] == 4 and avg["spl"] == round((1 + 8 / 12 + 1) / 4, 4)
    assert avg["extra_steps"] == 1.0 and avg["calls_per_success"] == round(17 / 3, 3)
    b = t["b"]["Reachability"]
    assert b["spl"] == 0.0 and b["extra_steps"] is None and b["calls_per_success"] is None
    # a model call without a known cost makes the cost unknown, not zero
    u = F.efficiency_table([_row("a", "Reachability", True, 8, 8, 3, 30, None)])["a"]["Reachability"]
    assert u["cost_per_success"] is None and u["calls_per_success"] == 3.0


class _Cfg:
    tasks, model, sim, physics, planners = "quarc", "m", "symbolic", "fast", ["a", "b"]
    paraphrases = jitter = 0


def test_outputs_show_efficiency_and_unsolvable(tmp_path):
    s = summarise(HAND_ROWS, ["a", "b"])
    assert s["efficiency"]["a"]["Reachability"]["spl"] == 0.5556
    assert s["planners"]["b"]["unsolvable"] == 1 and s["planners"]["a"]["unsolvable"] == 0
    assert s["unsolvable"] == [{"task": "t/6", "planner": "b", "seed": 0, "step": 2, "skill": "pull_bowl_closer",
                                "bowl": "yellow", "text": "unsolvable after step 2: pull_bowl_closer at the yellow bowl"}]
    write_outputs(_Cfg(), HAND_ROWS, tmp_path, log=lambda *a: None)
    md = (tmp_path / "table.md").read_text()
    assert "| a | Reachability | 0.556 | +2.00 | 7.50 | 750.0 | $0.0300 |" in md
    assert "- t/6 (b, seed 0): unsolvable after step 2: pull_bowl_closer at the yellow bowl" in md
    html = (tmp_path / "report.html").read_text()
    assert 'id="efficiency-table"' in html and "<td>0.556</td>" in html
    assert "unsolvable after step 2: pull_bowl_closer at the yellow bowl" in html
    assert json.loads((tmp_path / "summary.json").read_text())["efficiency"]["b"]["Average"]["spl"] == 0.0


def test_web_run_page_shows_them(tmp_path):
    from quarc.apps.web.app import WebApp, _finished_part
    from quarc.apps.web.runs import Run

    folder = tmp_path / "run1"
    folder.mkdir()
    (folder / "config.json").write_text(json.dumps({"config": {"tasks": "quarc", "planners": ["a", "b"],
                                                               "sim": "symbolic"}, "episodes": len(HAND_ROWS)}))
    (folder / "results.jsonl").write_text("".join(json.dumps(r) + "\n" for r in HAND_ROWS))
    html = _finished_part(WebApp(tmp_path), Run("run1", folder))
    assert 'id="efficiency-table"' in html and "<td>0.556</td>" in html and "<td>+2.00</td>" in html
    assert "unsolvable after step 2: pull_bowl_closer at the yellow bowl" in html


def test_steps_left_never_exceeds_what_the_reference_still_takes(builtin_tasks, plus):
    """The bound that cuts the search is sound: along every reference it is at most the steps
    the reference still takes (DONE included), and it is exact at the end."""
    from quarc.planners.oracle import steps_left
    from quarc.world.dynamics import apply

    tight = 0
    for t in builtin_tasks + plus:
        g, s, a = goal_for(t), initial_state(t), list(t.answer)
        for i, skill in enumerate(a):
            left = steps_left(g, s)
            assert left <= len(a) - i, (t.id, i, skill)
            tight += left == len(a) - i
            if skill != "DONE":
                s = apply(s, skill)[0]
        assert steps_left(g, s) == 1
    assert tight > 300  # it is not a bound that never bites


def test_an_eval_run_records_and_shows_the_deadlock(plus, tmp_path):
    """End to end: ``quarc eval`` of a planner that makes the issue's deadlock, symbolic world."""
    from quarc.eval.runner import EvalConfig, run_eval
    from quarc.planners import register
    from quarc.planners.registry import PLANNERS
    from quarc.planners.scripted import ScriptedPlanner

    t, empty, far = _deadlock(plus)

    class Deadlock(ScriptedPlanner):
        name = "deadlock"

        def reset(self, task):
            self.plan = [f"move_to_{empty}_bowl", "pull_bowl_closer", f"move_to_{far}_bowl", "pull_bowl_closer"]
            super().reset(task)

    register("deadlock", Deadlock, "test planner")
    try:
        cfg = EvalConfig(tasks="quarc-plus", planners=["deadlock", "oracle"], task_ids=[t.id], sim="symbolic",
                         image_size=None, out=str(tmp_path / "run"), progress=False, cache="off")
        run_eval(cfg, log=lambda m: None)
    finally:
        PLANNERS.unregister("deadlock")
    out = tmp_path / "run"
    rows = {r["planner"]: r for r in map(json.loads, (out / "results.jsonl").read_text().splitlines())}
    assert rows["deadlock"]["unsolvable_from"] == {"step": 2, "skill": "pull_bowl_closer", "bowl": empty}
    assert "unsolvable_from" not in rows["oracle"] and rows["oracle"]["success"]
    text = f"unsolvable after step 2: pull_bowl_closer at the {empty} bowl"
    assert text in (out / "table.md").read_text() and text in (out / "report.html").read_text()
    trace = json.loads((out / rows["deadlock"]["trace"]).read_text())
    assert trace["unsolvable_from"]["step"] == 2
    page = next((out / "episodes").glob("deadlock__*.html")).read_text()
    assert 'id="unsolvable-from"' in page and text in page
    s = json.loads((out / "summary.json").read_text())
    assert s["planners"]["deadlock"]["unsolvable"] == 1 and s["efficiency"]["oracle"]["Average"]["spl"] > 0
