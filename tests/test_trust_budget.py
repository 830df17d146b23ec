"""An instruction's amount words, its reference and its step budget agree (issue 12, case 7)."""

from __future__ import annotations

import pytest

from quarc.world.amounts import SCOOP_COST, budget_problem, fewest_scoops
from quarc.world.judge import EXTRA_STEPS

from helpers import bowl, task

pytestmark = pytest.mark.unit  # pure units: make test-fast


@pytest.mark.parametrize("text, fewest", [
    ("Put two scoops of beans into the red bowl.", 2),
    ("Put a scoop of beans into the red bowl.", 1),
    ("Scoop beans into the red bowl once.", 1),
    ("Put some beans into the red bowl.", 1),
    ("Put beans into the red bowl.", 1),
    ("Put a few beans into the red bowl.", 1),  # a few *beans*: one scoop holds many
    ("Put a few spoonfuls of beans into the red bowl.", 2),
    ("Add several scoops of beans to the red bowl.", 2),
    ("Put spoonfuls of beans into the red bowl.", 2),
    ("Move as many beans as you can into the red bowl in one scoop.", 1),
    ("Move as many beans as you can into the red bowl.", None),
    ("Put all the beans into the red bowl.", None),
])
def test_fewest_scoops_the_words_admit(text, fewest):
    assert fewest_scoops(text)[0] == fewest


def test_the_budget_fits_no_scoop_beyond_the_reference():
    assert EXTRA_STEPS < SCOOP_COST


def _one_scoop(instruction):
    return task([bowl("blue", 0.45, 0.0, "beans"), bowl("grey", 0.38, 0.23, tofu=True)],
                ["grasp_spoon", "move_to_blue_bowl", "scoop", "move_to_grey_bowl", "drop_food", "put_spoon_back", "DONE"],
                instruction)


@pytest.mark.parametrize("instruction, unfair", [
    ("Put some beans into the grey bowl.", False),
    ("Put a scoop of beans into the grey bowl.", False),
    ("Put a few spoonfuls of beans into the grey bowl.", True),
    ("Put as many beans as possible into the grey bowl.", True),
    # the judge accepts one or two scoops here, but two do not fit the budget of a one-scoop reference
    ("Put two scoops of beans into the grey bowl.", True),
])
def test_budget_problem(instruction, unfair):
    assert bool(budget_problem(_one_scoop(instruction))) is unfair


def test_no_instruction_of_either_source_admits_a_reading_its_budget_cannot_fit(v1, builtin):
    for ts in (v1, builtin):
        assert [(t.id, budget_problem(t)) for t in ts.tasks if budget_problem(t)] == []


def test_tasks_show_notes_an_unfair_budget(tmp_path, capsys):
    import yaml

    from quarc.apps.cli import main
    from test_trust_tasks import V1_TASK

    t = dict(V1_TASK, instruction="Put a few spoonfuls of bubble into the bowl with tofu pudding.")
    (tmp_path / "t.yaml").write_text(yaml.safe_dump({"general_easy": {1: t}}))
    assert main(["tasks", "show", "--tasks", str(tmp_path / "t.yaml")]) == 0
    assert "note: unfair budget: the instruction's 'a few spoonfuls'" in capsys.readouterr().out
