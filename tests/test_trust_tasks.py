"""Task files as a matrix: for each format a valid file, each kind of corruption, and its verdict.

Verdicts: ``valid``; ``repaired`` (read, with a note saying what was changed); ``invalid`` (the
task is listed invalid with the reason, the others are read); ``refused`` (the file cannot be
trusted at all: one clear error, or one invalid entry for the file in a folder).
"""

from __future__ import annotations

import copy
import json
import math

import pytest
import yaml

from quarc.errors import TaskSourceError
from quarc.suites import load_tasks
from quarc.tasks.sources import FORMAT

pytestmark = pytest.mark.unit  # pure units: make test-fast

V1_TASK = {
    "instruction": "Put a scoop of bubble into the bowl with tofu pudding.",
    "answer": ["grasp_spoon", "move_to_blue_bowl", "scoop", "move_to_grey_bowl", "drop_food", "put_spoon_back", "DONE"],
    "tool": ["spoon"],
    "containers": [
        {"x": 0.45, "y": -0.01, "type": "bowl", "color": "blue", "colorcode": "cornflowerblue",
         "food": {"type": "ball", "foodname": ["bubble"], "colorcode": ["black"], "amount": 1600, "position": [1, 1]}},
        {"x": 0.38, "y": 0.23, "type": "bowl", "color": "grey", "colorcode": "slategrey",
         "food": {"type": "None", "foodname": [], "colorcode": [], "amount": 0, "position": [1, 1]}},
    ],
}

SUITE_TASK = {
    "id": "general_easy/1", "category": "general_easy",
    "instruction": "Put a scoop of bubble into the bowl with tofu pudding.",
    "answer": list(V1_TASK["answer"]),
    "bowls": [
        {"color": "blue", "colorcode": "cornflowerblue", "x": 0.45, "y": -0.01, "tofu": False,
         "toppings": [{"name": "bubble", "colorcode": "black", "amount": 1600}]},
        {"color": "grey", "colorcode": "slategrey", "x": 0.38, "y": 0.23, "tofu": True, "toppings": []},
    ],
}


def _set(d, path, value):
    *head, last = path
    for k in head:
        d = d[k]
    if value is _DELETE:
        del d[last]
    else:
        d[last] = value


def _rename(d, path, new):
    *head, last = path
    for k in head:
        d = d[k]
    d[new] = d.pop(last)


_DELETE = object()
BLUE = ("containers", 0)
GREY = ("containers", 1)

# (name, change, verdict, fragment of the reason or note)
V1_CASES = [
    ("valid", lambda t: None, "valid", ""),
    ("unknown task key", lambda t: _rename(t, ("instruction",), "instrucion"), "invalid", "did you mean 'instruction'"),
    ("unknown food key", lambda t: _rename(t, (*BLUE, "food", "foodname"), "foodnames"), "invalid",
     "did you mean 'foodname'"),
    ("unknown container key", lambda t: _set(t, (*BLUE, "colour"), "red"), "invalid", "unknown key 'colour'"),
    ("amount as text", lambda t: _set(t, (*BLUE, "food", "amount"), "1400"), "invalid", "amount"),
    ("amount NaN", lambda t: _set(t, (*BLUE, "food", "amount"), math.nan), "invalid", "amount"),
    ("amount infinite", lambda t: _set(t, (*BLUE, "food", "amount"), math.inf), "invalid", "amount"),
    ("amount too large", lambda t: _set(t, (*BLUE, "food", "amount"), 99999), "invalid", "less than or equal to 2000"),
    ("amount negative", lambda t: _set(t, (*BLUE, "food", "amount"), -5), "invalid", "greater than or equal to 0"),
    ("amount fractional", lambda t: _set(t, (*BLUE, "food", "amount"), 1600.5), "invalid", "amount"),
    ("x off the table (digit typo)", lambda t: _set(t, (*BLUE, "x"), 4.5), "invalid", "on the table"),
    ("y off the table", lambda t: _set(t, (*GREY, "y"), -0.9), "invalid", "on the table"),
    ("x NaN", lambda t: _set(t, (*BLUE, "x"), math.nan), "invalid", "finite"),
    ("x a boolean", lambda t: _set(t, (*BLUE, "x"), True), "invalid", "x"),
    ("x range off the table", lambda t: _set(t, (*BLUE, "x"), [0.4, 3.0]), "invalid", "on the table"),
    ("colour missing", lambda t: _set(t, (*BLUE, "color"), _DELETE), "invalid", "color"),
    ("instruction not text", lambda t: _set(t, ("instruction",), 5), "invalid", "instruction"),
    ("answer not a list", lambda t: _set(t, ("answer",), "grasp_spoon"), "invalid", "answer"),
    ("answer names a missing bowl", lambda t: _set(t, ("answer", 1), "move_to_pink_bowl"), "invalid",
     "the table has"),
    ("source bowl emptied (goal: nothing)", lambda t: (_set(t, (*BLUE, "food", "amount"), 0),
                                                       _set(t, (*BLUE, "food", "foodname"), [])),
     "invalid", "achieves nothing the judge checks"),
    ("answer only DONE (goal: nothing)", lambda t: _set(t, ("answer",), ["DONE"]), "invalid", "achieves nothing"),
    ("source out of reach (reference fails)", lambda t: _set(t, (*BLUE, "x"), 0.78), "invalid", "fails the judge"),
    ("bowls overlap", lambda t: (_set(t, (*GREY, "x"), 0.47), _set(t, (*GREY, "y"), 0.05)), "invalid", "overlap"),
    ("two bowls one colour", lambda t: _set(t, (*GREY, "color"), "blue"), "invalid", "share the colour"),
    ("unknown food type", lambda t: _set(t, (*BLUE, "food", "type"), "soup"), "invalid", "unknown food type"),
    ("a tool the scene lacks", lambda t: _set(t, ("tool",), ["fork"]), "invalid", "Input should be 'spoon'"),
    ("empty instruction", lambda t: _set(t, ("instruction",), "  "), "invalid", "no instruction"),
    ("colour typo", lambda t: (_set(t, (*GREY, "color"), "gery")), "repaired", "typo"),
    ("gray for grey", lambda t: (_set(t, (*GREY, "color"), "gray"), _set(t, ("answer", 3), "move_to_gray_bowl")),
     "repaired", "read as 'grey'"),
    ("answer without DONE", lambda t: t["answer"].pop(), "repaired", "DONE appended"),
    ("placeholder step", lambda t: t["answer"].insert(0, "empty"), "repaired", "placeholder"),
    ("position as a range", lambda t: _set(t, (*BLUE, "x"), [0.44, 0.46]), "repaired", "sampled"),
    ("tofu bowl lists a topping", lambda t: _set(t, (*GREY, "food", "foodname"), ["bubble"]), "repaired",
     "tofu bowl"),
]


def _suite(task):
    return {"format": FORMAT, "name": "t", "version": 1, "tasks": [task]}


SB = ("bowls", 0)
ST = ("bowls", 1)
SUITE_CASES = [
    ("valid", lambda t: None, "valid", ""),
    ("misspelt toppings", lambda t: _rename(t, (*SB, "toppings"), "topings"), "invalid", "did you mean 'toppings'"),
    ("unknown task key", lambda t: _set(t, ("instructions",), "x"), "invalid", "did you mean 'instruction'"),
    ("tofu as text", lambda t: _set(t, (*ST, "tofu"), "false"), "invalid", "tofu"),
    ("amount as text", lambda t: _set(t, (*SB, "toppings", 0, "amount"), "1400"), "invalid", "amount"),
    ("amount too large", lambda t: _set(t, (*SB, "toppings", 0, "amount"), 5000), "invalid", "amount"),
    ("id a number", lambda t: _set(t, ("id",), 5), "invalid", "id"),
    ("id without category", lambda t: _set(t, ("id",), "seven"), "invalid", "<category key>/<number>"),
    ("category disagrees with id", lambda t: _set(t, ("category",), "obstacles"), "invalid", "not the one its id"),
    ("x off the table", lambda t: _set(t, (*SB, "x"), 3.54), "invalid", "does not stand on the table"),
    ("tofu bowl with toppings", lambda t: _set(t, (*ST, "toppings"), [{"name": "bubble", "amount": 3}]), "invalid",
     "tofu pudding and also lists toppings"),
    ("source emptied (goal: nothing)", lambda t: _set(t, (*SB, "toppings"), []), "invalid", "achieves nothing"),
    ("no bowls", lambda t: _set(t, ("bowls",), []), "invalid", "no bowls"),
    ("a tool the scene lacks", lambda t: _set(t, ("tool",), ["spoon", "fork"]), "invalid", "tool"),
    ("amount a boolean", lambda t: _set(t, (*SB, "toppings", 0, "amount"), True), "invalid", "amount"),
    ("topping without a name", lambda t: _set(t, (*SB, "toppings", 0, "name"), ""), "invalid", "name"),
    ("bowl x missing", lambda t: _set(t, (*SB, "x"), _DELETE), "invalid", "x"),
    ("colour typo", lambda t: _set(t, (*ST, "color"), "gery"), "repaired", "typo"),
]


def _read_v1(tmp_path, task):
    p = tmp_path / "t.yaml"
    p.write_text(yaml.safe_dump({"general_easy": {1: task}}))
    return load_tasks(p), "general_easy/1"


def _read_suite(tmp_path, task):
    p = tmp_path / "t.json"
    p.write_text(json.dumps(_suite(task)))
    return load_tasks(p), task.get("id") if isinstance(task.get("id"), str) else "task #1"


def _check(ts, tid, verdict, fragment):
    errors = {i.id: i.error for i in ts.invalid}
    if verdict == "invalid":
        assert tid in errors and fragment in errors[tid], errors
        assert not ts.tasks
        return
    assert not ts.invalid, errors
    (t,) = ts.tasks
    if verdict == "valid":
        assert not t.notes
    else:
        assert any(fragment in n for n in t.notes), t.notes


@pytest.mark.parametrize("name, change, verdict, fragment", V1_CASES, ids=[c[0] for c in V1_CASES])
def test_v1_task_file(tmp_path, name, change, verdict, fragment):
    t = copy.deepcopy(V1_TASK)
    change(t)
    ts, tid = _read_v1(tmp_path, t)
    _check(ts, tid, verdict, fragment)


@pytest.mark.parametrize("name, change, verdict, fragment", SUITE_CASES, ids=[c[0] for c in SUITE_CASES])
def test_suite_task(tmp_path, name, change, verdict, fragment):
    t = copy.deepcopy(SUITE_TASK)
    change(t)
    ts, tid = _read_suite(tmp_path, t)
    _check(ts, tid, verdict, fragment)


# --- whole files: refused, and never taking a folder down with them ------------------------------
def _dup_yaml():
    one = yaml.safe_dump({"general_easy": {1: V1_TASK}})
    return one + one.split("\n", 1)[1]  # the task number 1 a second time under general_easy


REFUSED = [
    ("YAML syntax", "t.yaml", "general_easy: [unclosed\n", "not valid YAML"),
    ("YAML key given twice", "t.yaml", _dup_yaml(), "given twice"),
    ("JSON syntax", "t.json", '{"format": "quarc-tasks/1", "tasks": [', "not valid JSON"),
    ("JSON key given twice", "t.json", '{"format": "quarc-tasks/1", "tasks": [], "tasks": []}', "given twice"),
    ("JSON NaN", "t.json", json.dumps(_suite(SUITE_TASK)).replace("0.45", "NaN"), "NaN is not a number"),
    ("suite key misspelt", "t.json", json.dumps({"format": FORMAT, "taskss": []}), "did you mean 'tasks'"),
    ("suite format unknown", "t.json", json.dumps({"format": "quarc-tasks/9", "tasks": []}), "unsupported format"),
    ("suite version not a number", "t.json", json.dumps({**_suite(SUITE_TASK), "version": "2"}), "version"),
    ("empty file", "t.yaml", "", "is empty"),
    ("not a mapping", "t.yaml", "- a\n- b\n", "expected a mapping"),
]


@pytest.mark.parametrize("name, fname, text, fragment", REFUSED, ids=[c[0] for c in REFUSED])
def test_a_file_that_cannot_be_trusted_is_refused_and_spares_its_folder(tmp_path, name, fname, text, fragment):
    (tmp_path / fname).write_text(text)
    with pytest.raises(TaskSourceError, match=fragment.replace("(", r"\(")):
        load_tasks(tmp_path / fname)
    (tmp_path / "z_good.yaml").write_text(yaml.safe_dump({"obstacles": {1: V1_TASK}}))
    ts = load_tasks(tmp_path)
    assert [t.id for t in ts.tasks] == ["obstacles/1"]
    assert [i.id for i in ts.invalid] == [fname] and fragment in ts.invalid[0].error


def test_a_bad_task_never_hides_the_others_of_its_file(tmp_path):
    bad = copy.deepcopy(V1_TASK)
    bad["containers"][0]["food"]["amount"] = "1400"
    p = tmp_path / "t.yaml"
    p.write_text(yaml.safe_dump({"general_easy": {1: V1_TASK, 2: bad, 3: V1_TASK}}))
    ts = load_tasks(p)
    assert [t.id for t in ts.tasks] == ["general_easy/1", "general_easy/3"]
    assert [i.id for i in ts.invalid] == ["general_easy/2"]


def test_one_id_in_two_files_reports_both_copies_and_uses_neither(tmp_path):
    (tmp_path / "a.yaml").write_text(yaml.safe_dump({"obstacles": {1: V1_TASK, 2: V1_TASK}}))
    broken = copy.deepcopy(V1_TASK)
    broken["containers"][0]["x"] = 4.5
    (tmp_path / "b.yaml").write_text(yaml.safe_dump({"obstacles": {1: V1_TASK, 3: broken}}))
    (tmp_path / "c.yaml").write_text(yaml.safe_dump({"obstacles": {3: V1_TASK}}))
    ts = load_tasks(tmp_path)
    assert [t.id for t in ts.tasks] == ["obstacles/2"]
    dups = sorted((i.id, i.source.rsplit("/", 1)[-1]) for i in ts.invalid)
    assert dups == [("obstacles/1", "a.yaml"), ("obstacles/1", "b.yaml"), ("obstacles/3", "b.yaml"),
                    ("obstacles/3", "c.yaml")]
    assert all("defined 2 times" in i.error for i in ts.invalid)
    assert "on the table" in next(i.error for i in ts.invalid if i.source.endswith("b.yaml") and i.id == "obstacles/3")


def test_one_id_twice_in_a_suite(tmp_path):
    p = tmp_path / "s.json"
    p.write_text(json.dumps({"format": FORMAT, "tasks": [SUITE_TASK, SUITE_TASK]}))
    ts = load_tasks(p)
    assert not ts.tasks and len(ts.invalid) == 2 and "defined 2 times" in ts.invalid[0].error


def test_tasks_show_on_a_folder_lists_its_invalid_tasks(tmp_path, capsys):
    from quarc.apps.cli import main

    broken = copy.deepcopy(V1_TASK)
    broken["containers"][0]["x"] = 4.5
    (tmp_path / "a.yaml").write_text(yaml.safe_dump({"obstacles": {1: V1_TASK, 2: broken}}))
    assert main(["tasks", "show", "--tasks", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "obstacles/2  INVALID" in out and "on the table" in out and "obstacles/1  [" in out
    assert main(["tasks", "show", "--tasks", str(tmp_path), "--json"]) == 0
    rows = [json.loads(x) for x in capsys.readouterr().out.splitlines()]
    assert {r["task"]: bool(r.get("invalid")) for r in rows} == {"obstacles/1": False, "obstacles/2": True}


def test_both_sources_read_clean(v1, builtin):
    """The published v1 files and the built-in suite: one inconsistent v1 task, nothing else."""
    assert [i.id for i in v1.invalid] == ["general_easy/3"] and len(v1.tasks) == 149
    assert not builtin.invalid and len(builtin.tasks) == 150 and builtin.version == 3
