"""Property-based tests of the readers of untrusted text: model answers, plan files, task files
and results files never crash, and never take a corrupt input for a valid one."""

from __future__ import annotations

import copy
import json
import math

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from quarc.errors import PlanFileError, QuarcError
from quarc.eval.planfile import PlanLine, parse_plan_line
from quarc.planners.parsing import display, lettered, parse_answer
from quarc.tasks.limits import MAX_AMOUNT, bowl_x_range, bowl_y_range
from quarc.tasks.sources import parse_text
from quarc.tasks.skills import skill_set

from test_trust_tasks import SUITE_TASK, V1_TASK, _suite

pytestmark = pytest.mark.unit  # pure units: make test-fast

FAST = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
COLORS = ("red", "green", "blue", "white", "grey", "purple")
SKILLS = skill_set(COLORS[:4])


# --- model answers ------------------------------------------------------------------------------------
_piece = st.one_of(
    st.sampled_from(["Output:", "Iteration 3:", "Description:", "**", "`", "\n", " ", "A.", "J)", "DONE", "-", "#"]),
    st.sampled_from(list(SKILLS) + [display(s) for s in SKILLS] + lettered(SKILLS)),
    st.text(max_size=20),
)


@FAST
@given(st.lists(_piece, max_size=40).map("".join))
def test_answer_parser_never_crashes_and_reads_only_real_skills(text):
    ans = parse_answer(text, SKILLS)
    assert all(s in SKILLS for s in ans.skills)
    assert ans.ok == bool(ans.steps)
    if not ans.ok:
        assert ans.problems


@FAST
@given(st.lists(st.sampled_from(SKILLS), min_size=1, max_size=12), st.booleans())
def test_answer_parser_reads_well_formed_answers_exactly(seq, by_name):
    letters = dict(zip(SKILLS, lettered(SKILLS)))
    body = "\n".join(f"Iteration {i}:\n    Output: {display(s) if by_name else letters[s]}" for i, s in enumerate(seq, 1))
    assert parse_answer("Description: plan\n" + body, SKILLS).skills == seq


def test_answer_parser_is_bounded():
    ans = parse_answer("Output: " + "x" * 20_000_000, SKILLS)
    assert not ans.ok and any("only the first" in p for p in ans.problems)


# --- plan files -------------------------------------------------------------------------------------------
_json = st.recursive(st.none() | st.booleans() | st.integers() | st.floats(allow_nan=False) | st.text(max_size=8),
                     lambda c: st.lists(c, max_size=4) | st.dictionaries(st.text(max_size=6), c, max_size=4),
                     max_leaves=12)
_plan_obj = st.fixed_dictionaries(
    {"task": st.one_of(st.text(max_size=12), _json), "plan": st.one_of(st.lists(st.text(max_size=12), max_size=5), _json)},
    optional={"mutation": _json, "plna": _json, "meta": _json, "note": _json})
_line = st.one_of(_plan_obj.map(json.dumps), _json.map(json.dumps), st.text(max_size=60))


@FAST
@given(_line)
def test_plan_line_reader_never_crashes_and_accepts_only_plans(line):
    try:
        entry = parse_plan_line(line, "f:1")
    except PlanFileError as e:
        assert str(e).startswith("f:1")
        return
    obj = json.loads(line)  # accepted: it must be a plan object of the schema, nothing else
    assert isinstance(obj, dict) and set(obj) <= set(PlanLine.model_fields)
    assert isinstance(obj["task"], str) and obj["task"] and entry.task == obj["task"]
    assert isinstance(obj["plan"], list) and all(isinstance(x, str) for x in obj["plan"])
    assert entry.plan == tuple(obj["plan"])


# --- task files ---------------------------------------------------------------------------------------------
_bad_value = st.one_of(st.text(max_size=6), st.just(math.nan), st.just(math.inf), st.just(-1), st.just(10 ** 6),
                       st.booleans(), st.none(), st.lists(st.integers(), max_size=3))
_v1_numbers = [("containers", 0, "x"), ("containers", 1, "y"), ("containers", 0, "food", "amount")]
_suite_numbers = [("bowls", 0, "x"), ("bowls", 1, "y"), ("bowls", 0, "toppings", 0, "amount")]


def _at(d, path):
    for k in path[:-1]:
        d = d[k]
    return d, path[-1]


def _valid_task_invariants(t):
    (x0, x1), (y0, y1) = bowl_x_range(), bowl_y_range()
    for b in t.bowls:
        assert x0 <= b.x <= x1 and y0 <= b.y <= y1
        assert all(0 <= tp.amount <= MAX_AMOUNT for tp in b.toppings)
    from quarc.suites.validity import reference_problem

    assert reference_problem(t) is None


def _load(doc, suffix):
    text = json.dumps(doc) if suffix == ".json" else __import__("yaml").safe_dump(doc)
    try:
        return parse_text(text, "mem", suffix)
    except QuarcError:
        return None


@FAST
@given(st.sampled_from(_v1_numbers), _bad_value, st.sampled_from([".yaml", ".json"]))
def test_a_corrupt_v1_number_is_never_valid(path, value, suffix):
    t = copy.deepcopy(V1_TASK)
    d, k = _at(t, path)
    original = d[k]
    d[k] = value
    got = _load({"general_easy": {"1": t}}, suffix)
    if got is None:
        return  # refused as a file (e.g. JSON cannot hold NaN)
    tasks, invalid = got
    if tasks:  # only a value the scene can hold may pass, and then the task must be sound
        assert isinstance(value, int) and not isinstance(value, bool) and value != original
        _valid_task_invariants(tasks[0])
    else:
        assert invalid


@FAST
@given(st.sampled_from(_suite_numbers), _bad_value)
def test_a_corrupt_suite_number_is_never_valid(path, value):
    t = copy.deepcopy(SUITE_TASK)
    d, k = _at(t, path)
    d[k] = value
    got = _load(_suite(t), ".json")
    if got is None:
        return
    tasks, invalid = got
    if tasks:
        assert isinstance(value, int) and not isinstance(value, bool)
        _valid_task_invariants(tasks[0])
    else:
        assert invalid


_paths = st.sampled_from([(), ("containers", 0), ("containers", 0, "food"), ("containers", 1)])


@FAST
@given(_paths, st.text(min_size=1, max_size=10))
def test_an_unknown_key_anywhere_makes_the_task_invalid(path, key):
    t = copy.deepcopy(V1_TASK)
    d = t
    for k in path:
        d = d[k]
    if key in d:
        return
    d[key] = 1
    tasks, invalid = parse_text(json.dumps({"general_easy": {"1": t}}), "mem", ".json")
    assert not tasks and "unknown key" in invalid[0].error


@FAST
@given(_json, st.sampled_from([".yaml", ".json"]))
def test_any_document_is_read_or_refused_never_crashed(doc, suffix):
    got = _load(doc, suffix)
    if got is not None:
        for t in got[0]:
            _valid_task_invariants(t)


# --- results files ----------------------------------------------------------------------------------------------
def _row(i):
    return {"task": f"general_easy/{i}", "category": "Semantic Reasoning", "planner": "oracle", "model": None, "seed": 0,
            "success": True, "reasons": [], "steps": 5, "model_calls": 0, "tokens": 0, "cost_usd": None,
            "wall_s": 0.5, "trace": None}


@FAST
@given(st.lists(st.one_of(st.integers(1, 8).map(lambda i: json.dumps(_row(i)).encode()),
                          st.binary(max_size=40).filter(lambda b: b"\n" not in b)), max_size=20),
       st.binary(max_size=20).filter(lambda b: b"\n" not in b))
def test_results_reader_keeps_every_valid_row_once_and_sets_the_rest_aside(tmp_path_factory, lines, tail):
    from quarc.eval.results import read_results

    p = tmp_path_factory.mktemp("r") / "results.jsonl"
    p.write_bytes(b"".join(x + b"\n" for x in lines) + tail)
    rows = read_results(p, repair=True)
    valid = [x for x in lines if x.startswith(b'{"task"')]
    assert [r["task"] for r in rows] == list(dict.fromkeys(json.loads(x)["task"] for x in valid))
    bad = [x for x in lines if x.strip() and not x.startswith(b'{"task"')]
    assert len(rows.aside) == len(bad) + (len(valid) - len(rows)) + bool(tail.strip())
    assert read_results(p).aside == [] and len(read_results(p)) == len(rows)
