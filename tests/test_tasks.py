import json

import pytest

from quarc.errors import TaskSourceError, UnknownNameError
from quarc.suites import load_tasks
from quarc.tasks import Category
from quarc.tasks.colors import edit_distance
from quarc.suites.generator import generate
from quarc.tasks.sources import dump_suite, parse_text, task_to_dict

pytestmark = []


def test_v1_reads_every_task_and_reports_the_inconsistent_one(v1):
    assert len(v1.tasks) == 149
    assert [i.id for i in v1.invalid] == ["general_easy/3"]
    err = v1.invalid[0].error
    assert "grey" in err and "blue, white, red" in err
    assert {t.category for t in v1.tasks} == set(Category)


def test_v1_ids_and_categories(v1):
    t = v1.get("obstacles/19")
    assert t.category is Category.COLLISION and t.category.title == "Collision Avoidance"
    assert t.answer[-1] == "DONE" and t.reference_steps == 14


def test_v1_placeholder_steps_are_dropped_and_reported(v1):
    t = v1.get("distance/1")
    assert "empty" not in t.answer
    assert t.answer[:2] == ("move_to_white_bowl", "pull_bowl_closer")
    assert any("placeholder" in n for n in t.notes)


def test_v1_colour_typos_and_grey(v1):
    assert "purple" in v1.get("general_easy/7").colors
    assert "purple" in v1.get("general_easy/29").colors
    t = v1.get("amount_ambiguity/29")
    assert t.answer[1] == "move_to_yellow_bowl" and any("typo" in n for n in t.notes)
    t = v1.get("amount_ambiguity/28")
    assert "grey" in t.colors and "move_to_grey_bowl" in t.answer


def test_v1_missing_done_and_tofu_with_toppings(v1):
    for tid in ("obstacles/29", "obstacles/30"):
        t = v1.get(tid)
        assert t.answer[-1] == "DONE" and any("DONE appended" in n for n in t.notes)
    blue = v1.get("general_easy/15").bowl("blue")
    assert blue.tofu and blue.toppings == ()
    assert any("tofu bowl" in n for n in v1.get("general_easy/15").notes)


def test_typo_distance_keeps_distinct_colours_apart():
    assert edit_distance("purlple", "purple") == 1
    assert edit_distance("yello", "yellow") == 1
    assert edit_distance("grey", "red") == 2


def test_folder_with_a_broken_file_goes_on(tmp_path, v1_path):
    (tmp_path / "a_broken.yaml").write_text("general_easy: [unclosed\n")
    (tmp_path / "b.yaml").write_text((v1_path / "obstacles.yaml").read_text())
    ts = load_tasks(tmp_path)
    assert len(ts.tasks) == 30
    assert ts.invalid[0].id == "a_broken.yaml" and "not valid YAML" in ts.invalid[0].error


def test_single_broken_file_is_an_error(tmp_path):
    p = tmp_path / "x.yaml"
    p.write_text(": : :\n  - [")
    with pytest.raises(TaskSourceError):
        load_tasks(p)
    with pytest.raises(TaskSourceError):
        load_tasks(tmp_path / "missing.yaml")
    with pytest.raises(UnknownNameError, match="did you mean 'quarc'"):
        load_tasks("quark")


def test_malformed_tasks_are_invalid_with_reasons(tmp_path):
    p = tmp_path / "t.yaml"
    p.write_text(
        "obstacles:\n"
        "  1: {instruction: hi, answer: [DONE]}\n"
        "  2: {instruction: hi, answer: [grasp_spoon, DONE], containers: [{x: 0.4, y: 0.0, color: red,"
        " food: {type: ball, foodname: [bubble], amount: lots}}]}\n"
        "  3: {instruction: hi, answer: [grasp_spoon, move_to_blue_bowl, scoop, move_to_red_bowl, drop_food,"
        " put_spoon_back, DONE], containers: [{x: [0.4, 0.5], y: 0.0, color: red, food: {type: None}},"
        " {x: 0.45, y: 0.2, color: blue, food: {type: ball, foodname: [bubble], amount: 1600}}]}\n"
        "  4: {instruction: hi, answer: [DONE], containers: [{x: 0.4, y: 0.0, color: red, food: {type: None}}]}\n"
        "nonsense:\n  1: {}\n"
    )
    ts = load_tasks(p)
    errs = {i.id: i.error for i in ts.invalid}
    assert "no containers" in errs["obstacles/1"]
    assert "amount" in errs["obstacles/2"]
    assert "unknown category key" in errs["nonsense"]
    assert "achieves nothing the judge checks" in errs["obstacles/4"]
    t = ts.get("obstacles/3")
    assert 0.4 <= t.bowls[0].x <= 0.5 and any("sampled" in n for n in t.notes)
    assert load_tasks(p).get("obstacles/3").bowls[0].x == t.bowls[0].x  # same seed, same sample


def test_builtin_suite_shape(builtin):
    assert len(builtin.tasks) == 150 and not builtin.invalid
    for c in Category:
        ids = [t.id for t in builtin.tasks if t.category is c]
        assert ids == [f"{c.key}/{i}" for i in range(1, 31)]


def test_builtin_suite_is_the_generator_output_for_seed_0(builtin):
    fresh = generate(seed=0, per_category=30)
    assert [task_to_dict(t) for t in fresh] == [task_to_dict(t) for t in builtin.tasks]


def test_generator_is_deterministic_and_round_trips():
    a = generate(seed=7, per_category=2)
    b = generate(seed=7, per_category=2)
    c = generate(seed=8, per_category=2)
    assert [task_to_dict(t) for t in a] == [task_to_dict(t) for t in b]
    assert [task_to_dict(t) for t in a] != [task_to_dict(t) for t in c]
    text = dump_suite(a, "x")
    back, invalid = parse_text(text, "mem", ".json")
    assert not invalid and [task_to_dict(t) for t in back] == [task_to_dict(t) for t in a]
    assert json.loads(text)["format"] == "quarc-tasks/1"
