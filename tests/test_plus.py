"""The compositional tier ``quarc-plus``: its shape, that every reference succeeds and the oracle
solves every task, that every constraint tag holds in the scene (checked with the predicates, not
with the generator's own bookkeeping), that each constraint's typical mistake fails, and that the
``quarc`` suite is untouched."""

from __future__ import annotations

import hashlib
import json
import math
from collections import Counter
from importlib import resources

import pytest

from quarc.suites.plus_generator import AMOUNT_RATIO, generate_plus
from quarc.suites.verify import handled_too_close
from quarc.eval.replay import replay
from quarc.planners.oracle import search
from quarc.suites import load_tasks
from quarc.tasks import skills as S
from quarc.tasks.model import CONSTRAINTS, Category
from quarc.tasks.sources import parse_text, task_to_dict
from quarc.world import predicates as P
from quarc.world.amounts import budget_problem
from quarc.world.constraints import SPATIAL, orders, posed
from quarc.world.goal import goal_for
from quarc.world.layout import DEFAULT_LAYOUT as L
from quarc.world.state import initial_state

#: sha256 of quarc/tasks/data/quarc.json (the built-in suite v3): the tier must not touch it.
QUARC_JSON_SHA256 = "f5dd508ef709dfc81005861db1c1a68c487cbb0dac4ce54d3265499f47870e4f"


@pytest.fixture(scope="module")
def plus():
    return load_tasks("quarc-plus")


def test_the_quarc_suite_file_is_unchanged():
    data = resources.files("quarc.tasks").joinpath("data", "quarc.json").read_bytes()
    assert hashlib.sha256(data).hexdigest() == QUARC_JSON_SHA256
    ts = load_tasks("quarc")
    assert len(ts) == 150 and not ts.invalid and all(t.constraints == () for t in ts)
    assert all("constraints" not in task_to_dict(t) for t in ts)


def test_plus_suite_shape(plus):
    assert len(plus.tasks) >= 150 and not plus.invalid and plus.version == 2
    for c in Category:
        ids = [t.id for t in plus.tasks if t.category is c]
        assert ids == [f"{c.key}/{i}" for i in range(1, len(ids) + 1)] and len(ids) >= 30
    for t in plus.tasks:
        assert len(t.constraints) >= 2 and set(t.constraints) <= set(CONSTRAINTS)
        assert list(t.constraints) == [c for c in CONSTRAINTS if c in t.constraints]
        assert 4 <= len(t.bowls) <= 7  # four or five, more only where a betweenness adds its anchors
    assert sum(4 <= len(t.bowls) <= 5 for t in plus.tasks) >= 140
    tags = Counter(c for t in plus.tasks for c in t.constraints)
    assert all(tags[c] >= 20 for c in CONSTRAINTS), tags
    assert max(n for t in plus.tasks for _, n in goal_for(t).scoops) == 3  # counts up to three scoops


def test_plus_file_is_the_generator_output(plus):
    # the generator draws each category's tasks in turn from its own stream: the first two of each
    # category of a run for two per category are the file's first two
    fresh = generate_plus(seed=0, per_category=2)
    head = [t for t in plus.tasks if int(t.index) <= 2]
    assert [task_to_dict(t) for t in fresh] == [task_to_dict(t) for t in head]


def test_every_plus_reference_succeeds_in_the_symbolic_world(plus):
    for t in plus.tasks:
        ep, _ = replay(t, list(t.answer))
        assert ep.verdict.success, (t.id, ep.verdict.reasons)
        assert budget_problem(t) is None, t.id


def test_the_oracle_solves_every_plus_task_within_the_reference(plus):
    for t in plus.tasks:
        plan = search(initial_state(t), goal_for(t), t.colors, t.reference_steps, L)
        assert plan is not None and len(plan) <= t.reference_steps, t.id


def _holder(t, s, goal) -> bool:
    return P.obstacle_blocked_holder(s, L)


def _reach(t, s, goal) -> bool:
    return any(not L.reachable(S.SCOOP, s.bowl(src).x, s.bowl(src).y) for (src, _, _), _ in goal.scoops)


def _door(t, s, goal) -> bool:
    return goal.uses_door and P.obstacle_blocked_dumbwaiter(s, L) and goal.dumbwaiter is not None


def _quantity(t, s, goal) -> bool:
    for (src, _, top), _ in goal.scoops:
        others = [b.amount_of(top) for b in s.bowls if b.color != src and b.amount_of(top) > 0]
        mine = s.bowl(src).amount_of(top)
        if others and all(AMOUNT_RATIO[0] - 0.1 <= mine / o <= AMOUNT_RATIO[1] + 0.1 for o in others):
            return True  # the source is the fuller one, by 4 to 6.5 times (to the rounding of amounts to 10)
    return False


def _relative(t, s, goal) -> bool:
    used = {k[0] for k, _ in goal.scoops} | {k[1] for k, _ in goal.scoops}
    labels = Counter(b.food_label for b in t.bowls)
    return bool(SPATIAL.search(t.instruction)) and any(labels[t.bowl(c).food_label] > 1 for c in used)


def _multi(t, s, goal) -> bool:
    return orders(goal) >= 2


CHECKS = {"holder": _holder, "reach": _reach, "door": _door, "quantity": _quantity, "relative": _relative,
          "multi": _multi}


def test_every_tag_holds_in_the_scene_and_no_constraint_goes_untagged(plus):
    assert set(CHECKS) == set(CONSTRAINTS)
    for t in plus.tasks:
        s, goal = initial_state(t), goal_for(t)
        for c in t.constraints:
            assert CHECKS[c](t, s, goal), f"{t.id} is tagged {c} but its scene does not pose it"
        assert posed(t, L, goal) == set(t.constraints), t.id


def _without_pull_of(answer, color):
    out, skip = [], False
    for i, sk in enumerate(answer):
        if sk == S.move_skill(color) and i + 1 < len(answer) and answer[i + 1] == S.PULL_BOWL_CLOSER:
            skip = True
            continue
        if skip:
            skip = False
            continue
        out.append(sk)
    return out


def _typical_mistakes(t):
    """Each tag's typical mistake, made from the reference answer alone."""
    s, goal = initial_state(t), goal_for(t)
    ans = list(t.answer)
    out = {}
    if "reach" in t.constraints:
        far = next(src for (src, _, _), _ in goal.scoops if not L.reachable(S.SCOOP, s.bowl(src).x, s.bowl(src).y))
        out["reach"] = _without_pull_of(ans, far)
    if "holder" in t.constraints:
        blocker = P.holder_blockers(s, L)[0]
        if S.PULL_BOWL_CLOSER in ans and _without_pull_of(ans, blocker) != ans:
            out["holder"] = _without_pull_of(ans, blocker)
        else:  # sent up before the spoon is taken: take the spoon first
            i = ans.index(S.OPEN_DUMBWAITER)
            removal = ans[i:i + 5]
            rest = ans[:i] + ans[i + 5:]
            j = rest.index(S.PUT_SPOON_BACK) + 1
            out["holder"] = rest[:j] + removal + rest[j:]
    if "door" in t.constraints:
        out["door"] = _without_pull_of(ans, P.door_blockers(s, L)[0])
    if "quantity" in t.constraints:
        src, twin = next((src, b.color) for (src, _, top), _ in goal.scoops for b in s.bowls
                         if b.color != src and b.amount_of(top) > 0)
        out["quantity"] = [sk.replace(f"_{src}_", f"_{twin}_") for sk in ans]
    if "multi" in t.constraints and len(goal.scoops) > 1:
        (src, dst, _), n = goal.scoops[0]
        drop = [S.move_skill(src), S.SCOOP, S.move_skill(dst), S.DROP_FOOD]
        plan, k = list(ans), 0
        while k < n:
            i = next(i for i in range(len(plan)) if plan[i:i + 4] == drop)
            del plan[i:i + 4]
            k += 1
        out["multi"] = plan
    return out


def test_each_constraints_typical_mistake_fails(plus):
    made = Counter()
    for t in plus.tasks:
        for c, plan in _typical_mistakes(t).items():
            assert plan != list(t.answer)
            ep, _ = replay(t, plan)
            assert not ep.verdict.success, f"{t.id}: the {c} mistake succeeds: {plan}"
            made[c] += 1
    assert all(made[c] >= 20 for c in ("reach", "holder", "door", "quantity", "multi")), made


def test_relative_phrases_have_a_look_alike_that_a_careless_reading_takes(plus):
    for t in plus.tasks:
        if "relative" not in t.constraints:
            continue
        goal = goal_for(t)
        (src, dst, top), n = goal.scoops[0]
        fails = 0
        for b in t.bowls:
            if b.color in (src, dst):
                continue
            for role in (src, dst):
                if b.food_label == t.bowl(role).food_label:
                    plan = [sk.replace(f"_{role}_", f"_{b.color}_") for sk in t.answer]
                    ep, _ = replay(t, plan)
                    assert not ep.verdict.success, (t.id, plan)
                    fails += 1
        assert fails >= 1, t.id


def test_constraints_round_trip_and_bad_tags_are_refused():
    t = load_tasks("quarc-plus").tasks[0]
    doc = {"format": "quarc-tasks/1", "tasks": [task_to_dict(t)]}
    back, invalid = parse_text(json.dumps(doc), "mem", ".json")
    assert not invalid and back[0].constraints == t.constraints
    bad = dict(task_to_dict(t), constraints=["reach", "holdr"])
    dup = dict(task_to_dict(t), id=t.category.key + "/99", constraints=["reach", "reach"])
    back, invalid = parse_text(json.dumps({"tasks": [bad, dup]}), "mem", ".json")
    assert not back and len(invalid) == 2
    errs = {i.id: i.error for i in invalid}
    assert "holdr" in errs[t.id] and "listed twice" in errs[t.category.key + "/99"]


def test_plus_bowls_that_are_pulled_or_lifted_are_ones_the_arm_can_take(plus):
    for t in plus.tasks:
        assert handled_too_close(t) is None, t.id
        assert all(math.hypot(b.x, b.y) >= 0.33 for b in t.bowls)


def test_constraint_table_counts_a_task_in_each_of_its_constraints():
    from quarc.eval.table import constraint_table, markdown, success_table

    def row(task, ok, tags=None):
        r = {"task": task, "category": "Collision Avoidance", "planner": "p", "success": ok}
        return dict(r, constraints=tags) if tags else r

    rows = [row("obstacles/1", True, ["reach", "holder"]), row("obstacles/2", False, ["holder", "multi"]),
            row("obstacles/3", True)]
    t = constraint_table(rows, ["p"])["p"]
    assert (t["reach"]["success"], t["reach"]["episodes"]) == (1, 1)
    assert (t["holder"]["success"], t["holder"]["episodes"]) == (1, 2)
    assert (t["multi"]["success"], t["multi"]["episodes"]) == (0, 1)
    assert (t["All tagged"]["success"], t["All tagged"]["episodes"]) == (1, 2)
    assert "door" not in t
    assert constraint_table([row("obstacles/3", True)], ["p"]) == {}
    md = markdown(success_table(rows, ["p"]), constraint_table(rows, ["p"]))
    assert "| holder | 50.0 (1/2) |" in md and "| All tagged | 50.0 (1/2) |" in md


def test_eval_on_quarc_plus_reports_by_constraint_and_quarc_does_not(tmp_path):
    from quarc.apps.cli import main
    for src, tagged in (("quarc-plus", True), ("quarc", False)):
        out = tmp_path / src
        assert main(["eval", "--planner", "oracle", "--tasks", src, "--sim", "symbolic", "--limit", "1",
                     "--out", str(out)]) == 0
        summary = json.loads((out / "summary.json").read_text())
        assert ("constraints" in summary) is tagged
        assert ("By constraint" in (out / "table.md").read_text()) is tagged
        assert ('id="constraints-table"' in (out / "report.html").read_text()) is tagged
        rows = [json.loads(line) for line in (out / "results.jsonl").read_text().splitlines()]
        assert all(("constraints" in r) is tagged for r in rows) and len(rows) == 5
        if tagged:
            assert summary["constraints"]["oracle"]["All tagged"]["rate"] == 100.0


def test_tasks_generate_plus_tier(tmp_path):
    from quarc.apps.cli import main
    out = tmp_path / "p.json"
    assert main(["tasks", "generate", "--tier", "plus", "--per-category", "1", "--out", str(out)]) == 0
    doc = json.loads(out.read_text())
    assert doc["generator"]["tier"] == "plus" and doc["version"] == 2 and len(doc["tasks"]) == 5
    assert all(len(t["constraints"]) >= 2 for t in doc["tasks"])
    ts = load_tasks(out)
    assert not ts.invalid and [t.constraints for t in ts] == [tuple(t["constraints"]) for t in doc["tasks"]]
