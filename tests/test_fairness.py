"""Every built-in task decidable from what the planner is given (issue 26): amounts that show in
the image, no left or right without whose, the scene facts stated (quarc.world.perceptible)."""

import json
from dataclasses import replace

import pytest

from quarc.apps.cli import main
from quarc.models.scripted import ScriptedModel
from quarc.planners import create
from quarc.planners.prompts import EXAMPLE_IDS
from quarc.suites import load_tasks
from quarc.tasks.model import Bowl, Category, Task, Topping
from quarc.tasks.sources import parse_text
from quarc.world.perceptible import (FILL_MARGIN, SCENE_FACTS, amount_references, facts_problem, quantity_problem,
                                     viewpoint_problem)

pytestmark = pytest.mark.filterwarnings("ignore")


@pytest.fixture(scope="module")
def suites():
    return {n: load_tasks(n) for n in ("quarc", "quarc-plus")}


def _task(instruction, bowls, answer, knowledge=()):
    return Task(id="amount_ambiguity/1", category=Category.QUANTITY, instruction=instruction, answer=tuple(answer),
                bowls=tuple(bowls), knowledge=knowledge)


def _balls(color, x, y, name, amount, code="plum"):
    return Bowl(color, color, x, y, toppings=(Topping(name, code, amount),))


SCOOP = ["grasp_spoon", "move_to_yellow_bowl", "scoop", "move_to_blue_bowl", "drop_food", "put_spoon_back", "DONE"]


def test_amount_references_name_the_bowl_and_its_look_alikes():
    bowls = [_balls("yellow", 0.40, 0.29, "taro balls", 1600), _balls("grey", 0.55, 0.07, "taro balls", 1300),
             _balls("red", 0.55, -0.14, "kidney beans", 1400), Bowl("blue", "blue", 0.37, -0.02, tofu=True)]
    (ref,) = amount_references(_task("Put a scoop of taro balls from the fuller bowl of taro balls into the blue "
                                     "bowl.", bowls, SCOOP))
    assert ref.named == "yellow" and ref.more and ref.rivals == ("grey",)
    # no other taro balls, the words name no food: every bowl of food is a rival
    only = [bowls[0], bowls[2], bowls[3]]
    (ref,) = amount_references(_task("Scoop from the bowl with more items into the blue bowl.", only, SCOOP))
    assert ref.rivals == ("red",)
    assert amount_references(_task("Put a scoop of taro balls into the blue bowl.", bowls, SCOOP)) == []
    # "only a few": the named bowl is the less full one
    few = [_balls("yellow", 0.40, 0.29, "taro balls", 200), bowls[1], bowls[3]]
    (ref,) = amount_references(_task("Use the bowl of taro balls with only a few in it: one scoop into the blue "
                                     "bowl.", few, SCOOP))
    assert not ref.more and ref.rivals == ("grey",)


def test_the_image_check_tells_1600_against_1300_from_1600_against_400():
    """general_easy/20's layout, the issue's example: 1300 balls look as full as 1600, 400 do not."""
    t = load_tasks("quarc-plus@1").get("general_easy/20")
    grey = next(b for b in t.bowls if b.color == "grey")
    assert grey.amount == 1300
    why = quantity_problem(t)
    assert why and "yellow bowl is named as the fuller one" in why and f"under {FILL_MARGIN}" in why
    fair = replace(t, bowls=tuple(replace(b, toppings=(replace(b.toppings[0], amount=400),)) if b is grey else b
                                  for b in t.bowls))
    assert quantity_problem(fair) is None


def test_viewpoint_words_must_say_whose():
    bowls = [Bowl("blue", "blue", 0.4, 0.0, tofu=True)]
    bad = ["Put a scoop into the bowl furthest to your left.", "Scoop from the leftmost bowl.",
           "Take a scoop from the bowl closest to you.", "the second bowl of tofu pudding from your right"]
    good = ["Put a scoop into the bowl furthest to the robot's left.", "Scoop from the rightmost bowl (from the "
            "robot's side).", "Take a scoop from the bowl closest to the robot.", "Put a scoop into the blue bowl."]
    for text in bad:
        assert viewpoint_problem(_task(text, bowls, ["DONE"])), text
    for text in good:
        assert viewpoint_problem(_task(text, bowls, ["DONE"])) is None, text


def test_facts_a_task_needs_must_be_stated():
    bowls = [_balls("yellow", 0.75, 0.0, "taro balls", 1600), Bowl("blue", "blue", 0.4, 0.0, tofu=True)]
    pull = ["move_to_yellow_bowl", "pull_bowl_closer"] + SCOOP
    assert "staging spot" in facts_problem(_task("Put a scoop of taro balls into the blue bowl.", bowls, pull))
    told = _task("Put a scoop of taro balls into the blue bowl.", bowls, pull, tuple(SCENE_FACTS.items()))
    assert facts_problem(told) is None
    assert facts_problem(_task("Put a scoop of taro balls into the blue bowl.", bowls, SCOOP)) is None


def test_both_built_in_suites_pass_the_word_and_fact_checks_and_their_old_versions_do_not(suites):
    for ts in suites.values():
        for t in ts.tasks:
            assert viewpoint_problem(t) is None and facts_problem(t) is None, t.id
        assert dict(ts.tasks[0].knowledge) == SCENE_FACTS
    old = load_tasks("quarc-plus@1")
    assert old.version == 1 and sum(viewpoint_problem(t) is not None for t in old.tasks) == 32
    assert load_tasks("quarc@2").version == 2


def test_new_versions_keep_every_id_layout_and_reference():
    for new, old in (("quarc", "quarc@2"), ("quarc-plus", "quarc-plus@1")):
        a, b = load_tasks(new), load_tasks(old)
        assert [t.id for t in a.tasks] == [t.id for t in b.tasks]
        for x, y in zip(a.tasks, b.tasks):
            assert x.answer == y.answer and [(c.color, c.x, c.y) for c in x.bowls] == [(c.color, c.x, c.y)
                                                                                    for c in y.bowls]


def test_a_suites_knowledge_is_read_and_unknown_facts_are_refused():
    task = {"id": "distance/1", "instruction": "Put a scoop of taro balls into the blue bowl.",
            "answer": ["move_to_yellow_bowl", "pull_bowl_closer"] + SCOOP,
            "bowls": [{"color": "yellow", "x": 0.75, "y": 0.0, "toppings": [{"name": "taro balls", "amount": 1600}]},
                      {"color": "blue", "x": 0.4, "y": 0.0, "tofu": True}]}
    doc = {"format": "quarc-tasks/1", "knowledge": {"staging": "One spot."}, "tasks": [task]}
    (t,), invalid = parse_text(json.dumps(doc), "mem", ".json")
    assert not invalid and t.knowledge == (("staging", "One spot."),)
    doc["knowledge"] = {"stagign": "One spot."}
    with pytest.raises(Exception, match="did you mean 'staging'"):
        parse_text(json.dumps(doc), "mem", ".json")


def _system(name, task, **opts):
    model = ScriptedModel(lambda m, p: "Output: A. DONE")
    p = create(name, model=model, **opts)
    p.reset(task)
    return p.system


def test_the_paper_planners_keep_the_papers_prompt_unless_told_the_facts(suites):
    task = suites["quarc-plus"].get("distance/1")
    assert task.id not in {i for pair in EXAMPLE_IDS for i in pair}
    facts = list(SCENE_FACTS.values())
    plain = _system("cot-sc-sa", task)
    assert not any(f in plain for f in facts)
    told = _system("cot-sc-sa", task, knowledge=True)
    assert all(f"\n{i}. {f}" in told for i, f in enumerate(facts, 5))
    assert told.replace("".join(f"\n{i}. {f}" for i, f in enumerate(facts, 5)), "") == plain
    assert all(f in _system("cot-sc-sav", task) for f in facts)  # the project's planner is told by default
    assert not any(f in _system("cot-sc-sav", task, knowledge=False) for f in facts)
    v1_like = replace(task, knowledge=())
    assert _system("cot-sc-sa", v1_like, knowledge=True) == plain  # nothing stated: the paper's text


def test_tasks_check_reports_counts_and_failures(tmp_path, capsys):
    good = {"id": "spatial_relationship/1", "instruction": "Put a scoop of taro balls into the bowl furthest to "
                                                            "the robot's left.",
            "answer": ["grasp_spoon", "move_to_yellow_bowl", "scoop", "move_to_blue_bowl", "drop_food",
                       "put_spoon_back", "DONE"],
            "bowls": [{"color": "yellow", "x": 0.45, "y": -0.1, "toppings": [{"name": "taro balls", "amount": 1600}]},
                      {"color": "blue", "x": 0.4, "y": 0.2, "tofu": True}, {"color": "red", "x": 0.6, "y": 0.05,
                                                                             "tofu": True}]}
    bad = {**good, "id": "spatial_relationship/2",
           "instruction": "Put a scoop of taro balls into the bowl furthest to your left."}
    f = tmp_path / "s.json"
    f.write_text(json.dumps({"format": "quarc-tasks/1", "knowledge": {"camera": "The camera faces the robot."},
                             "tasks": [good, bad]}))
    assert main(["tasks", "check", "--tasks", str(f), "--check", "viewpoint", "--check", "facts"]) == 1
    out = capsys.readouterr().out
    assert "2 tasks, 1 pass every check, 1 fail" in out and "viewpoint    2 instructions: 1 pass, 1 fail" in out
    assert "FAIL spatial_relationship/2" in out and "'left'" in out
    assert main(["tasks", "check", "--tasks", str(f), "--check", "facts", "--json", "-"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["checks"] == {"facts": {"applies": 1, "pass": 1, "fail": 0}} and rep["failures"] == []
    with pytest.raises(SystemExit):
        main(["tasks", "check", "--tasks", str(f), "--check", "quantitty"])
    (tmp_path / "bad.json").write_text(json.dumps({"format": "quarc-tasks/1", "tasks": [{**good, "answer": ["DONE"]}]}))
    assert main(["tasks", "check", "--tasks", str(tmp_path / "bad.json"), "--check", "viewpoint"]) == 1
    assert "INVALID spatial_relationship/1" in capsys.readouterr().out


@pytest.mark.slow
def test_every_amount_a_built_in_task_names_shows_in_the_image(suites):
    """The image check on every built-in task that names a bowl by its amount (92 renders, 44 s here)."""
    for ts in suites.values():
        for t in ts.tasks:
            assert quantity_problem(t) is None, t.id


def test_a_runs_knowledge_setting_reaches_the_model_planners():
    from quarc.eval.runner import EvalConfig, planner_settings
    from quarc.planners.registry import create_for_run

    model = ScriptedModel(lambda m, p: "Output: A. DONE")
    for value, name, told in ((None, "cot-sc-sa", False), (True, "cot-sc-sa", True), (None, "cot-sc-sav", True),
                              (False, "cot-sc-sav", False), (True, "naive-llm", True)):
        p = create_for_run(name, planner_settings(EvalConfig(knowledge=value)), model)
        assert p.knowledge is told, (value, name)
    assert create_for_run("oracle", planner_settings(EvalConfig(knowledge=True))) is not None  # model-free: not taken


def test_every_built_in_spatial_phrase_beats_its_runner_up_by_its_margin(suites):
    """The margins checked at generation hold in the frozen files (docs/WORLD.md, "Spatial phrases
    and their margins"): each phrase, read back word for word, is one that plus_phrases finds clear in
    the first layout and after the reference's pulls, naming the same bowl; each quarc phrase's bowl
    beats the runner-up by 0.10 m of its measure."""
    import math

    from quarc.suites import generator as G
    from quarc.suites.paraphrase import _plus_phrase, _relation
    from quarc.suites.plus_generator import _noun
    from quarc.suites.plus_phrases import phrases
    from quarc.suites.variant_checks import plan_of
    from quarc.world.layout import DEFAULT_LAYOUT as L

    n = 0
    for t in suites["quarc-plus"].tasks:
        if "relative" not in t.constraints:
            continue
        plan = plan_of(t)
        phrase, _role = _plus_phrase(t, plan)
        chosen = t.bowl(phrase.chosen)
        cands = [b.color for b in t.bowls if b.food_label == chosen.food_label]
        pos0 = {b.color: (b.x, b.y) for b in t.bowls}
        after = dict(pos0)
        for p in (plan.door_pull, plan.pull):
            if p is not None:
                after[p.color] = L.staging_xy
        anchors = [b.color for b in t.bowls if b.color not in cands]
        found = {(p.text, p.chosen) for p in phrases(_noun(chosen), cands, anchors, [pos0, after], L)}
        assert (phrase.text, phrase.chosen) in found, (t.id, phrase.text)
        n += 1
    assert n == 49
    centre = (0.50, 0.0)
    m = 0
    for t in suites["quarc"].tasks:
        if t.category is not Category.RELATIVE:
            continue
        rel, anchor, _where, role = _relation(t)
        steps = [s for s in t.answer if s.startswith("move_to_")]
        chosen = t.bowl(steps[0][8:-5] if role == "source" else steps[1][8:-5])
        others = [b for b in t.bowls if b.food_label == chosen.food_label and b is not chosen]
        dw, a = L.dumbwaiter_xy, (t.bowl(anchor) if anchor else None)
        f = {"holder": lambda b: L.holder_distance(b.x, b.y), "robot": lambda b: math.hypot(b.x, b.y),
             "dumbwaiter": lambda b: math.hypot(b.x - dw[0], b.y - dw[1]),
             "centre": lambda b: math.hypot(b.x - centre[0], b.y - centre[1]), "left": lambda b: -b.y,
             "right": lambda b: b.y, "beside": lambda b: math.hypot(b.x - a.x, b.y - a.y) if a else 0.0}[rel]
        assert others and all(f(o) - f(chosen) >= 0.10 - 1e-9 for o in others), t.id
        assert G.where_phrases(rel, anchor)
        m += 1
    assert m == 30
