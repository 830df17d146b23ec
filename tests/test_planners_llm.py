"""Every mechanism of the model-based planners, driven by scripted model answers."""

import importlib.util

import pytest

from quarc.eval.episode import run_episode
from quarc.models.scripted import ScriptedModel
from quarc.planners import create
from quarc.planners.parsing import lettered, parse_answer
from quarc.tasks.skills import skill_set

pytestmark = pytest.mark.unit  # pure units: make test-fast

LLM_PLANNERS = ["naive-llm", "naive-mllm", "cot", "cot-sc", "cot-sc-sa", "sc-sample"]


@pytest.fixture
def far(v1):
    return v1.get("distance/1")  # the white bowl is too far: pull it first


@pytest.fixture
def easy(v1):
    return v1.get("general_easy/4")  # one bowl of toppings (white), one of tofu (purple)


def letters(task):
    s = skill_set(task.colors)
    return dict(zip(s, lettered(s)))


def seq(task, step, skills, description="plan"):
    L = letters(task)
    return f"Description: {description}\n" + "\n".join(
        f"Iteration {step + i}:\n    Output: {L[s]}" for i, s in enumerate(skills))


def one(task, skill, description=None):
    L = letters(task)
    return (f"Description: {description}\n" if description else "") + f"Output: {L[skill]}"


def user_texts(model):
    return [m[0][1].text for m in model.calls]


@pytest.mark.parametrize("name", LLM_PLANNERS)
def test_each_planner_completes_the_reference_when_the_model_gives_it(name, easy):
    ref = list(easy.answer)

    def answer(messages, params):
        step = messages[1].text.rstrip().count("Iteration")
        if name in ("cot-sc", "cot-sc-sa"):
            return seq(easy, step, ref[step - 1:])
        return one(easy, ref[step - 1], "next" if name in ("cot", "sc-sample") else None)

    model = ScriptedModel(answer)
    ep = run_episode(easy, create(name, model=model))
    assert ep.verdict.success and ep.plan == ref, ep.verdict.reasons
    per_step = 5 if name == "sc-sample" else 1
    assert ep.model_calls == per_step * len(ref) == len(model.calls)
    assert all(s.trace["calls"][0]["raw"] for s in ep.steps)


def test_images_go_only_to_image_planners(easy):
    from dataclasses import replace

    from quarc.planners.base import Observation
    from quarc.world.state import initial_state

    obs = Observation(easy.id, easy.instruction, tuple(easy.object_list()), skill_set(easy.colors), 1, 10, (), (),
                      initial_state(easy), lambda s: None, image=b"\x89PNG fake")
    for name, expect in [("naive-llm", 0), ("naive-mllm", 1), ("cot", 1), ("cot-sc", 1)]:
        model = ScriptedModel([seq(easy, 1, list(easy.answer))] * 2)
        p = create(name, model=model)
        p.reset(easy)
        d = p.act(obs)
        assert len(model.calls[0][0][1].images) == expect, name
        assert d.trace["calls"][0]["images"] == expect
    # an array (a caller's own renderer) is sent as the PNG the episode loop would have made
    pytest.importorskip("fpng")
    import numpy as np

    from quarc.planners.base import encode_png

    rgb = np.random.default_rng(1).integers(0, 256, (18, 32, 3), dtype=np.uint8)
    model = ScriptedModel([seq(easy, 1, list(easy.answer))])
    p = create("naive-mllm", model=model)
    p.reset(easy)
    p.act(replace(obs, image=rgb))
    assert model.calls[0][0][1].images == (encode_png(rgb),)
    text_only = ScriptedModel([one(easy, "grasp_spoon")], vision=False)
    p = create("naive-mllm", model=text_only)
    p.reset(easy)
    d = p.act(replace(obs))
    assert d.trace["calls"][0]["images_dropped"] == 1


def test_cot_sc_votes_and_asks_on_a_discrepancy(easy):
    ref = list(easy.answer)
    wrong = ["grasp_spoon", "move_to_purple_bowl", "scoop", "move_to_white_bowl", "drop_food", "put_spoon_back", "DONE"]
    answers = [
        seq(easy, 1, ref),  # step 1: plan the reference
        seq(easy, 2, wrong[1:]),  # step 2: now proposes purple; the buffer says white
        "Output: " + letters(easy)["move_to_white_bowl"],  # discrepancy: the model picks the majority
    ] + [seq(easy, k, ref[k - 1:]) for k in range(3, len(ref) + 1)]
    model = ScriptedModel(answers)
    p = create("cot-sc", model=model)
    ep = run_episode(easy, p)
    st = ep.steps[1]
    assert st.trace["vote"] == {"candidate": "move_to_purple_bowl", "majority": "move_to_white_bowl", "votes": 1, "total": 1}
    assert st.trace["discrepancy"]["chosen"] == "move_to_white_bowl"
    assert [c["purpose"] for c in st.trace["calls"]] == ["plan", "discrepancy"]
    assert "disagree about iteration 2" in st.trace["calls"][1]["user"]
    assert st.skill == "move_to_white_bowl" and ep.verdict.success and p.discrepancies == 1
    # the rejected sequence was not stored; the buffer for step 3 holds the reference's prediction
    assert st.trace["buffer_after"]["3"] == ["scoop"]


def test_cot_sc_without_discrepancy_makes_one_call_per_step(easy):
    ref = list(easy.answer)
    model = ScriptedModel([seq(easy, k, ref[k - 1:]) for k in range(1, len(ref) + 1)])
    ep = run_episode(easy, create("cot-sc", model=model))
    assert ep.model_calls == len(ref)
    assert ep.steps[-1].trace["vote"]["votes"] == len(ref) - 1  # every earlier plan predicted DONE here


def test_cot_sc_sa_feedback_clears_the_buffer_and_reaches_the_next_prompt(far):
    bad = ["grasp_spoon", "move_to_white_bowl", "scoop", "move_to_blue_bowl", "drop_food", "put_spoon_back", "DONE"]
    fix = ["put_spoon_back", "move_to_white_bowl", "pull_bowl_closer", "grasp_spoon", "move_to_white_bowl", "scoop",
           "move_to_blue_bowl", "drop_food", "DONE"]
    answers = [seq(far, 1, bad), seq(far, 2, bad[1:]), seq(far, 3, bad[2:]), seq(far, 3, fix)]
    answers += [seq(far, 3 + k, fix[k:]) for k in range(1, len(fix))]
    model = ScriptedModel(answers)
    ep = run_episode(far, create("cot-sc-sa", model=model), step_limit=20)
    st = ep.steps[2]
    assert st.skill == "put_spoon_back" and st.trace["replans"] == 1 and st.trace["buffer_cleared"] == 1
    assert st.trace["affordance"][0]["feasible"] is False
    assert st.trace["affordance"][0]["failures"][0]["predicate"] == "reachable"
    assert st.trace["buffer_before"] and "4" in st.trace["buffer_after"] and st.trace["buffer_after"]["4"] == ["move_to_white_bowl"]
    feedback = "Cannot do scoop because the white bowl is too far"
    assert feedback not in st.trace["calls"][0]["user"] and feedback in st.trace["calls"][1]["user"]
    assert all(feedback in c["user"] for s in ep.steps[3:] for c in s.trace["calls"])
    assert ep.verdict.success and not any(s.outcome and not s.outcome.feasible for s in ep.steps)


def test_cot_sc_sa_replan_bound(far):
    bad = ["grasp_spoon", "move_to_white_bowl", "scoop", "DONE"]
    model = ScriptedModel([seq(far, 1, bad), seq(far, 2, bad[1:])] + [seq(far, 3, bad[2:])] * 3)
    ep = run_episode(far, create("cot-sc-sa", model=model, max_replans=2))
    last = ep.steps[-1]
    assert last.skill == "DONE" and last.trace["replan_exhausted"] and last.trace["replans"] == 2
    assert len(last.trace["calls"]) == 3 and len(model.calls) == 5
    assert not ep.verdict.success


def test_cot_sc_sa_counts_a_replan_whose_answer_cannot_be_read(far):
    bad = ["grasp_spoon", "move_to_white_bowl", "scoop", "DONE"]
    model = ScriptedModel([seq(far, 1, bad), seq(far, 2, bad[1:]), seq(far, 3, bad[2:]), "???", "!!!"])
    ep = run_episode(far, create("cot-sc-sa", model=model))
    last = ep.steps[-1]
    assert last.skill == "DONE" and last.trace["unparsed"] and last.trace["buffer_cleared"] == 1
    assert last.trace["affordance"][0]["feasible"] is False
    assert last.trace["replans"] == 1


def test_parse_failure_is_recorded_and_re_asked(easy):
    model = ScriptedModel(["I think the robot should do something nice.", "still no format",])
    ep = run_episode(easy, create("naive-llm", model=model))
    st = ep.steps[0]
    assert st.skill == "DONE" and st.trace["unparsed"]
    assert [c["purpose"] for c in st.trace["calls"]] == ["plan", "plan-retry"]
    assert st.trace["calls"][0]["raw"] == "I think the robot should do something nice."
    assert "could not be read" in st.trace["calls"][1]["user"]
    assert not ep.verdict.success and ep.done


def test_cot_sc_falls_back_to_the_buffer_on_garbage(easy):
    ref = list(easy.answer)
    model = ScriptedModel([seq(easy, 1, ref), "???", "!!!"] + [seq(easy, k, ref[k - 1:]) for k in range(3, len(ref) + 1)])
    ep = run_episode(easy, create("cot-sc", model=model))
    assert ep.steps[1].skill == ref[1] and "buffer's majority" in ep.steps[1].trace["policy"]
    assert ep.verdict.success


def test_done_ends_the_episode(easy):
    model = ScriptedModel([one(easy, "DONE")])
    ep = run_episode(easy, create("naive-llm", model=model))
    assert ep.plan == ["DONE"] and ep.done and not ep.verdict.success and len(model.calls) == 1


def test_step_limit_is_a_parameter(easy):
    model = ScriptedModel(lambda m, p: one(easy, "move_to_white_bowl"))
    ep = run_episode(easy, create("naive-llm", model=model), step_limit=4)
    assert len(ep.steps) == 4 and not ep.done and len(model.calls) == 4
    ep = run_episode(easy, create("naive-llm", model=model))
    assert len(ep.steps) == easy.reference_steps + 3


def test_sc_sample_votes_over_k_samples(easy):
    L = letters(easy)
    answers = [f"Output: {L['grasp_spoon']}", "junk", f"Output: {L['move_to_white_bowl']}", f"Output: {L['grasp_spoon']}", "junk"]
    model = ScriptedModel(answers)
    p = create("sc-sample", model=model, samples=5)
    p.reset(easy)
    from quarc.planners.base import Observation
    from quarc.world.state import initial_state

    obs = Observation(easy.id, easy.instruction, tuple(easy.object_list()), skill_set(easy.colors), 1, 10, (), (),
                      initial_state(easy), lambda s: None)
    d = p.act(obs)
    assert d.skill == "grasp_spoon" and len(d.stats.calls) == 5
    assert d.trace["vote"]["counts"] == {"grasp_spoon": 2, "move_to_white_bowl": 1}
    assert all(params.temperature == 0.7 for _, params in model.calls)


def test_parser_tolerates_noise():
    skills = skill_set(["white", "blue", "pink"])
    text = ("**Description:** The blue bowl looks fuller.\n\nIteration 1: Output: J. grasp spoon\n"
            "Iteration 2:\n  - Output: `move_to_blue_bowl`\nIteration 3:\n    Output - A) scoop\n"
            "Iteration 4:\n    OUTPUT: N\nIteration 5:\n    output: c. drop food\nIteration 6:\n    Output: I. DONE.")
    a = parse_answer(text, skills)
    assert a.description == "The blue bowl looks fuller."
    assert a.skills == ["grasp_spoon", "move_to_blue_bowl", "scoop", "move_to_pink_bowl", "drop_food", "DONE"]
    assert [s.iteration for s in a.steps] == [1, 2, 3, 4, 5, 6]
    assert parse_answer("J. grasp spoon", skills).skills == ["grasp_spoon"]
    bad = parse_answer("I would rather not.", skills)
    assert not bad.ok and bad.problems and bad.raw == "I would rather not."
    mixed = parse_answer("Output: L. move to blue bowl", skills)  # letter L is the white bowl
    assert mixed.skills == ["move_to_blue_bowl"] and "the name is used" in mixed.problems[0]


def test_planners_need_a_model():
    from quarc.errors import QuarcError

    with pytest.raises(QuarcError, match="needs a model"):
        create("cot-sc-sa")


def test_user_prompts_can_be_swapped(tmp_path, easy):
    (tmp_path / "output_single.txt").write_text("ANSWER WITH Output: <letter>. <skill> AND NOTHING ELSE\n")
    model = ScriptedModel([one(easy, "DONE")])
    p = create("naive-llm", model=model, prompt_dir=tmp_path)
    run_episode(easy, p)
    assert "ANSWER WITH Output" in model.calls[0][0][0].text


@pytest.mark.parametrize("kind", ["single", "cot", "sequence"])
def test_answer_grammars_compile_and_end_at_done(kind):
    if importlib.util.find_spec("llama_cpp") is None:
        pytest.skip("llama-cpp-python is not installed")
    from quarc.models.local import llama_cpp_module
    from quarc.planners.grammar import answer_grammar

    llama_cpp = llama_cpp_module()

    g = answer_grammar(skill_set(["white", "blue"]), kind)
    llama_cpp.LlamaGrammar.from_string(g, verbose=False)
    assert "{" not in g  # bounded repetitions make llama.cpp's sampler crawl
    if kind == "sequence":
        step = next(line for line in g.splitlines() if line.startswith("step ::="))
        assert "DONE" not in step and '"I. DONE"' in g
