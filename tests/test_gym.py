import gymnasium as gym
import pytest
from gymnasium.utils.env_checker import check_env

import quarc.gym  # noqa: F401  registers quarc/QuARC-v0
from quarc.tasks.skills import skill_set


def test_env_checker_symbolic():
    env = gym.make("quarc/QuARC-v0", task="obstacles/1")
    check_env(env.unwrapped, skip_render_check=True)


def test_reference_episode_through_the_env(builtin):
    task = builtin.get("obstacles/1")
    env = gym.make("quarc.gym:quarc/QuARC-v0", task="obstacles/1")
    obs, info = env.reset(seed=0)
    assert "Instruction:" in obs["text"] and info["predicates"]["obstacle_blocked_holder"] is True
    skills = skill_set(task.colors)
    total = 0.0
    for s in task.answer:
        obs, r, term, trunc, info = env.step(skills.index(s))
        total += r
    assert term and not trunc and total == 1.0 and info["verdict"]["success"]


def test_infeasible_action_reports_feedback_and_failure():
    env = gym.make("quarc/QuARC-v0", task="obstacles/1")
    env.reset(seed=0)
    task = env.unwrapped.task
    obs, r, term, trunc, info = env.step(skill_set(task.colors).index("grasp_spoon"))
    assert info["affordance"]["feasible"] is False and "Cannot do grasp_spoon" in info["feedback"]
    obs, r, term, trunc, info = env.step(skill_set(task.colors).index("DONE"))
    assert term and r == 0.0 and not info["verdict"]["success"]


def test_truncation_at_the_step_limit():
    env = gym.make("quarc/QuARC-v0", task="general_easy/1")
    env.reset(seed=0)
    n = 0
    while True:
        n += 1
        _, _, term, trunc, info = env.step(0)  # scoop without a spoon: no effect
        if term or trunc:
            break
    assert trunc and n == env.unwrapped.limit and "verdict" in info


@pytest.mark.slow
def test_env_checker_mujoco():
    pytest.importorskip("quarc.robot.world")
    env = gym.make("quarc/QuARC-v0", task="obstacles/1", sim="mujoco", render_mode="rgb_array")
    check_env(env.unwrapped)


def _play(env, task, plan, seed):
    obs, info = env.reset(seed=seed)
    skills = skill_set(task.colors)
    for s in plan:
        obs, r, term, trunc, info = env.step(skills.index(s))
        if term or trunc:
            break
    return obs, r, info


def test_a_fault_strikes_and_its_recovery_fits_the_step_limit(builtin):
    """``scoop-empty`` at P=1: the first scoop comes up empty, one more step is allowed, and the
    reference with that scoop done again still succeeds."""
    task = builtin.get("general_easy/1")
    env = gym.make("quarc/QuARC-v0", task="general_easy/1", faults=["scoop-empty=1"])
    env.reset(seed=0)
    assert env.unwrapped.limit == task.reference_steps + 3
    plan = list(task.answer)
    i = plan.index("scoop")
    obs, r, info = _play(env, task, plan[: i + 1] + plan[i:], seed=0)
    assert [f["fault"] for f in info["injected"]] == ["scoop-empty"]
    assert info["injected"][0]["step"] == i + 1 and "empty" in info["injected"][0]["effect"]
    assert env.unwrapped.limit == task.reference_steps + 4
    assert r == 1.0 and info["verdict"]["success"]


def test_faults_drawn_from_the_reset_seed_are_those_of_an_eval_episode(builtin):
    from quarc.eval.episode import run_episode
    from quarc.planners.scripted import ScriptedPlanner
    from quarc.world.faults import FaultPlan

    task = builtin.get("general_easy/1")
    rates = {"drop-miss": 0.5, "scoop-empty": 0.5}
    env = gym.make("quarc/QuARC-v0", task="general_easy/1", faults=rates)
    seen = set()
    for seed in range(8):
        _, _, info = _play(env, task, list(task.answer), seed)
        ep = run_episode(task, ScriptedPlanner(list(task.answer)), faults=FaultPlan(dict(rates), seed, task.id))
        assert info["injected"] == ep.injected, seed
        seen.add(tuple(f["fault"] for f in info["injected"]))
    assert len(seen) > 1  # the seeds draw different faults


def test_a_perturbed_object_list_is_what_the_text_shows(builtin):
    env = gym.make("quarc/QuARC-v0", task="general_easy/1", perturb={"miss-bowl": 1.0})
    obs, info = env.reset(seed=3)
    (p,) = info["perturbed"]
    left_out = p["detail"].split("the ", 1)[1].split(" bowl", 1)[0]
    listed = obs["text"].split("Initial object list: ", 1)[1].split("\n", 1)[0]
    assert f"{left_out} bowl" not in listed and "bowl" in listed


@pytest.mark.parametrize("kw, says", [
    ({"faults": ["scoop-emty"]}, "did you mean 'scoop-empty'"),
    ({"faults": {"scoop-empty": 2}}, "P must be from 0 to 1"),
    ({"faults": {"scoop-empty": "high"}}, "P must be a number"),
    ({"faults": "scoop-empty"}, "not a string"),
    ({"perturb": ["miss-bowls"]}, "did you mean 'miss-bowl'"),
])
def test_bad_faults_and_perturbations_are_one_line_errors(kw, says):
    with pytest.raises(gym.error.Error, match=says.replace("(", r"\(")) as e:
        gym.make("quarc/QuARC-v0", task="general_easy/1", **kw)
    assert "\n" not in str(e.value)
