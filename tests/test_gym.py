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
