"""Robustness variants of the built-in suites: paraphrases and jittered layouts.

Every variant must keep its task solvable (the reference succeeds in the symbolic world), its
typical mistakes failing, its goal and its constraints (checked here with the predicates, not
taken from the maker); runs with variants key them apart, aggregate mean and worst-of-K, and
resume without counting anything twice.
"""

from __future__ import annotations

import json
import math
from dataclasses import replace

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from quarc.suites.jitter import layouts
from quarc.suites.paraphrase import phrasings
from quarc.suites.variant_checks import NotTemplated, plan_of, typical_mistakes
from quarc.errors import QuarcError
from quarc.eval.replay import replay
from quarc.eval.variant_scores import variant_scores
from quarc.suites import load_tasks
from quarc.tasks import skills as S
from quarc.suites.variants import expand
from quarc.tasks.variants import base_id, variant_id
from quarc.world import predicates as P
from quarc.world.constraints import posed
from quarc.world.goal import goal_for
from quarc.world.layout import DEFAULT_LAYOUT as L
from quarc.world.state import initial_state

SUITES = {"quarc": load_tasks("quarc"), "quarc-plus": load_tasks("quarc-plus")}


def _goal(t):
    g = goal_for(t)
    return g.scoops, g.named_count, g.dumbwaiter, g.started


def assert_same_task(t, v, mistakes):
    """``v`` keeps ``t``'s meaning and difficulty, checked from the predicates."""
    assert _goal(v) == _goal(t)
    assert posed(v) == posed(t)
    if t.constraints:
        assert posed(v) == set(t.constraints)
    assert replay(v, v.answer)[0].verdict.success
    for m in mistakes:
        assert not replay(v, m)[0].verdict.success, m
    s0, s1 = initial_state(t), initial_state(v)
    assert P.obstacle_blocked_holder(s0, L) == P.obstacle_blocked_holder(s1, L)
    assert P.obstacle_blocked_dumbwaiter(s0, L) == P.obstacle_blocked_dumbwaiter(s1, L)
    for (src, dst, _top), _n in goal_for(t).scoops:  # a far bowl stays out of reach, a near one in it
        for c, skill in ((src, S.SCOOP), (dst, S.DROP_FOOD)):
            a, b = t.bowl(c), v.bowl(c)
            assert L.reachable(skill, a.x, a.y) == L.reachable(skill, b.x, b.y)


@pytest.mark.parametrize("suite", list(SUITES))
def test_every_reference_reads_back_as_the_plan_it_was_made_from(suite):
    for t in SUITES[suite]:
        assert tuple(plan_of(t).steps()) == t.answer


@pytest.mark.parametrize("suite", list(SUITES))
def test_typical_mistakes_include_each_constraints_mistake(suite):
    """Leaving out a pull, the look-alike or the less full bowl: each task has failing mistakes,
    and the mistakes of a task that pulls a bowl include the plan without that pull."""
    for t in list(SUITES[suite])[::10]:
        ms = typical_mistakes(t)
        assert ms and all(not replay(t, m)[0].verdict.success for m in ms)
        plan = plan_of(t)
        if plan.pull is not None:
            assert list(replace(plan, pull=None).steps()) in ms


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(suite=st.sampled_from(list(SUITES)), index=st.integers(0, 149), seed=st.integers(0, 2**16))
def test_every_paraphrase_keeps_the_task(suite, index, seed):
    t = SUITES[suite].tasks[index]
    texts = phrasings(t, 2, seed)
    assert texts[0] == t.instruction and texts[1] != t.instruction
    assert_same_task(t, replace(t, instruction=texts[1]), typical_mistakes(t))


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(suite=st.sampled_from(list(SUITES)), index=st.integers(0, 149), seed=st.integers(0, 2**16))
def test_every_jittered_layout_keeps_the_task(suite, index, seed):
    t = SUITES[suite].tasks[index]
    lays = layouts(t, 2, seed)
    assert lays[0] == t.bowls and lays[1] != t.bowls
    v = replace(t, bowls=lays[1])
    for a, b in zip(t.bowls, v.bowls):  # the same bowls, each moved a little, none onto another
        assert (a.color, a.toppings, a.tofu) == (b.color, b.toppings, b.tofu)
        assert math.hypot(a.x - b.x, a.y - b.y) <= 0.03 + 1e-3
    for i, a in enumerate(v.bowls):
        for b in v.bowls[i + 1:]:
            assert math.hypot(a.x - b.x, a.y - b.y) >= 0.18 - 1e-9
    assert_same_task(t, v, typical_mistakes(t))


@pytest.mark.slow
@pytest.mark.parametrize("suite", list(SUITES))
def test_every_task_of_the_built_in_suites_has_three_phrasings_and_three_layouts(suite):
    for t in SUITES[suite]:
        ms = typical_mistakes(t)
        for text in phrasings(t, 3)[1:]:
            assert_same_task(t, replace(t, instruction=text), ms)
        for bowls in layouts(t, 3)[1:]:
            assert_same_task(t, replace(t, bowls=bowls), ms)


@pytest.mark.slow
@pytest.mark.parametrize("suite", list(SUITES))
def test_every_combination_of_a_phrasing_and_a_layout_keeps_the_task(suite):
    """``--paraphrases 3 --jitter 3`` runs each phrasing with each layout; each was checked with
    the task's own layout or phrasing only, so the four new combinations are checked here."""
    for t in SUITES[suite]:
        ms = typical_mistakes(t)
        for v in expand(t, 3, 3):
            if v.paraphrase and v.jitter:
                assert_same_task(t, v, ms)


def test_a_pairing_that_does_not_keep_the_task_refuses_the_run(monkeypatch):
    """Each pairing of another phrasing with another layout is checked when the variants are
    made; one that fails is a one-line error naming it (here the check is made to fail)."""
    from quarc.suites import variant_checks

    t = SUITES["quarc"].get("distance/4")
    assert [v.id for v in expand(t, 2, 2)] == [f"distance/4~{x}" for x in ("p0j0", "p0j1", "p1j0", "p1j1")]
    seen = []

    def fails(task, variant, mistakes, layout=L):
        seen.append(variant.id)
        return "the goal differs"

    monkeypatch.setattr(variant_checks, "check_variant", fails)
    with pytest.raises(QuarcError, match=r"distance/4~p1j1: phrasing 1 with layout 1 does not keep the task") as e:
        expand(t, 2, 2)
    assert seen == ["distance/4~p1j1"] and "\n" not in str(e.value)


def test_variants_are_deterministic_and_seeded():
    t = SUITES["quarc-plus"].get("distance/3")
    assert phrasings(t, 3, 0) == phrasings(t, 3, 0) and layouts(t, 3, 0) == layouts(t, 3, 0)
    assert phrasings(t, 3, 0) != phrasings(t, 3, 1) and layouts(t, 3, 0) != layouts(t, 3, 1)
    vs = expand(t, 2, 3)
    assert [v.id for v in vs] == [variant_id(t.id, p, j) for p in range(2) for j in range(3)]
    assert {base_id(v.id) for v in vs} == {t.id} and all(v.variant_of == t.id for v in vs)
    assert vs[0].instruction == t.instruction and vs[0].bowls == t.bowls


def test_a_paraphrase_that_changes_the_count_is_never_drawn():
    """The quarc generator's "Scoop X from the bowl ..." names no count: a task whose words name
    one scoop never gets it (the judge would then accept more scoops)."""
    for t in SUITES["quarc"].select(categories=["spatial_relationship"]):
        for text in phrasings(t, 3)[1:]:
            assert goal_for(replace(t, instruction=text)).named_count == goal_for(t).named_count


def test_tasks_not_made_from_templates_are_refused(v1):
    t = v1.tasks[0]
    with pytest.raises(NotTemplated, match="--paraphrases: .* was not made by quarc's generators"):
        phrasings(t, 2)
    with pytest.raises(NotTemplated, match="--jitter"):
        layouts(t, 2)
    with pytest.raises(QuarcError, match="1..10"):
        phrasings(SUITES["quarc"].tasks[0], 11)


def test_robustness_is_the_mean_and_the_worst_of_each_tasks_variants():
    def row(task, p, ok, error=None, cons=None):
        r = {"task": f"{task}~p{p}", "variant_of": task, "paraphrase": p, "planner": "x", "seed": 0,
             "category": "Semantic Reasoning", "success": ok, "constraints": cons}
        return dict(r, error=error) if error else r
    rows = [row("a/1", 0, True), row("a/1", 1, False), row("a/1", 2, True),
            row("a/2", 0, True), row("a/2", 1, True), row("a/2", 2, False, error="boom"),
            row("a/3", 0, True, cons=["reach"]), row("a/3", 1, True, cons=["reach"]),
            {"task": "a/4", "planner": "x", "seed": 0, "category": "Semantic Reasoning", "success": True}]
    t = variant_scores(rows)["x"]
    groups = {g["task"]: g for g in t["tasks"]}
    assert set(groups) == {"a/1", "a/2", "a/3"}  # a/4 is no variant
    assert (groups["a/1"]["k"], groups["a/1"]["worst"]) == (3, False)
    assert (groups["a/2"]["k"], groups["a/2"]["missing"], groups["a/2"]["worst"]) == (2, 1, True)
    avg = t["categories"]["Average"]
    assert avg == {"tasks": 3, "mean": round(100 * (2 / 3 + 1 + 1) / 3, 1), "worst": 66.7, "missing": 1}
    assert t["constraints"]["reach"]["worst"] == 100.0 and variant_scores(rows[-1:]) == {}


def test_a_run_with_variants_keys_them_apart_and_resumes_without_double_counting(tmp_path):
    from quarc.eval.runner import EvalConfig, run_eval

    out = tmp_path / "run"
    cfg = EvalConfig(tasks="quarc", planners=["reference"], task_ids=["obstacles/2"], sim="symbolic",
                     image_size=None, out=str(out), progress=False, paraphrases=2, jitter=2)
    s = run_eval(cfg, log=lambda m: None)
    rows = [json.loads(x) for x in (out / "results.jsonl").read_text().splitlines()]
    assert sorted(r["task"] for r in rows) == [f"obstacles/2~p{p}j{j}" for p in range(2) for j in range(2)]
    assert all(r["variant_of"] == "obstacles/2" and r["success"] for r in rows)
    assert {(r["paraphrase"], r["jitter"]) for r in rows} == {(0, 0), (0, 1), (1, 0), (1, 1)}
    v = s["variants"]
    assert v["k"] == 4 and v["planners"]["reference"]["categories"]["Average"]["worst"] == 100.0
    assert "worst-of-4" in (out / "table.md").read_text()
    assert 'id="variants-table"' in (out / "report.html").read_text()
    # the trace holds the phrasing the planner was given
    p1 = next(r for r in rows if r["paraphrase"] == 1)
    trace = json.loads((out / p1["trace"]).read_text())
    assert trace["instruction"] != SUITES["quarc"].get("obstacles/2").instruction
    # resuming runs nothing again; another number of variants is another run
    s2 = run_eval(cfg.replace(resume=True), log=lambda m: None)
    assert s2["episodes"] == 4 and len((out / "results.jsonl").read_text().splitlines()) == 4
    with pytest.raises(QuarcError, match="other settings .*paraphrases"):
        run_eval(cfg.replace(resume=True, paraphrases=3), log=lambda m: None)


def test_runs_without_variants_are_unchanged(tmp_path):
    from quarc.eval.runner import EvalConfig, run_eval

    out = tmp_path / "plain"
    s = run_eval(EvalConfig(tasks="quarc", planners=["reference"], task_ids=["general_easy/1"], sim="symbolic",
                            image_size=None, out=str(out), progress=False), log=lambda m: None)
    row = json.loads((out / "results.jsonl").read_text())
    assert "variants" not in s and not {"variant_of", "paraphrase", "jitter"} & set(row)
    assert "Robustness" not in (out / "table.md").read_text()


def test_bench_planners_carries_the_reference_and_fails_the_typical_mistake():
    from quarc.apps.bench_planners import MODEL_PLANNERS, bench_planners

    res = bench_planners("quarc-plus", limit=2)
    assert set(res["reference"]) == set(res["mistake"]) == set(MODEL_PLANNERS)
    assert all(c["success"] == c["episodes"] == 2 for c in res["reference"].values())
    assert all(c["success"] == 0 for c in res["mistake"].values())
    assert res["reference"]["sc-sample"]["calls_per_step"] == 5.0
