"""The rendered prompts of one task for each planner, pinned. Regenerate with UPDATE_GOLDEN=1."""

import os
from pathlib import Path

import pytest

from quarc.models.scripted import ScriptedModel
from quarc.planners import create
from quarc.planners.base import Observation
from quarc.suites import load_tasks
from quarc.tasks.skills import skill_set
from quarc.world.state import initial_state

pytestmark = pytest.mark.unit  # pure units: make test-fast

GOLDEN = Path(__file__).parent / "golden"
PLANNERS = ["naive-llm", "naive-mllm", "cot", "cot-sc", "cot-sc-sa", "sc-sample"]


def rendered(name: str) -> str:
    task = load_tasks("quarc").get("distance/3")
    model = ScriptedModel(lambda m, p: "Output: I. DONE")
    planner = create(name, model=model, samples=1) if name == "sc-sample" else create(name, model=model)
    planner.reset(task)
    if name == "cot-sc-sa":
        planner.feedback.append("In iteration 3, Cannot do scoop because the white bowl is too far to scoop from "
                                "(0.74 m away); put the spoon back, then move to the white bowl and pull it closer first.")
    history = ("grasp_spoon", "move_to_" + task.colors[0] + "_bowl")
    obs = Observation(task.id, task.instruction, tuple(task.object_list()), skill_set(task.colors), 3, 12, history, (),
                      initial_state(task), lambda s: None, image=b"PNG" if planner.uses_image else None)
    planner.act(obs)
    system, user = model.calls[0][0]
    return f"=== system ===\n{system.text}=== user ({len(user.images)} image) ===\n{user.text}"


@pytest.mark.parametrize("name", PLANNERS)
def test_golden_prompt(name):
    path = GOLDEN / f"{name}.txt"
    text = rendered(name)
    if os.environ.get("UPDATE_GOLDEN"):
        path.write_text(text)
    assert path.exists(), f"missing {path}; run with UPDATE_GOLDEN=1"
    assert text == path.read_text()


def test_prompts_differ_where_the_planners_differ():
    texts = {n: rendered(n) for n in PLANNERS}
    assert "Previous affordance feedback" in texts["cot-sc-sa"] and "Previous affordance feedback" not in texts["cot-sc"]
    assert "Iteration [number]:" in texts["cot-sc"] and "Iteration [number]:" not in texts["cot"]
    assert "Description:" in texts["cot"] and "Description:" not in texts["naive-llm"].split("# Examples")[0]
    assert "(0 image)" in texts["naive-llm"] and "(1 image)" in texts["naive-mllm"]
    assert texts["naive-mllm"].replace("(1 image)", "") != texts["naive-llm"].replace("(0 image)", "")
