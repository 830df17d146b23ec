"""The Gymnasium env refuses what it cannot honour: steps after the end, actions outside the
space, unknown reset options."""

from __future__ import annotations

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")

import quarc.gym  # noqa: E402,F401
from gymnasium import error  # noqa: E402

from quarc.gym import QuarcEnv  # noqa: E402


def _make():
    return gym.make("quarc/QuARC-v0", task="general_easy/1", sim="symbolic")


@pytest.mark.parametrize("action", [17, -1, 10 ** 30, 1.9, "3", True, None, np.float32(2.0), np.array([1, 2])],
                         ids=repr)
def test_actions_outside_the_space_raise(action):
    env = _make()
    env.reset()
    with pytest.raises(error.InvalidAction):
        env.step(action)


def test_indices_of_the_space_work_as_ints_or_numpy_ints():
    env = _make()
    env.reset()
    for a in (9, np.int64(1), np.array(3)):  # grasp_spoon, stir, close_dumbwaiter
        env.step(a)


def test_stepping_after_the_end_raises_instead_of_scoring_again(builtin):
    env = QuarcEnv(task="general_easy/1")
    _, info = env.reset()
    skills = info["skills"]
    for s in builtin.get("general_easy/1").answer:
        _, reward, terminated, truncated, _ = env.step(skills.index(s))
    assert terminated and reward == 1.0
    with pytest.raises(error.ResetNeeded):
        env.step(skills.index("DONE"))
    env.reset()
    env.step(skills.index("DONE"))  # a new episode after reset


def test_truncated_episodes_end_too():
    env = QuarcEnv(task="general_easy/1", extra_steps=0)
    _, info = env.reset()
    n = len(env.task.answer)
    for _ in range(n):
        _, _, terminated, truncated, _ = env.step(info["skills"].index("stir"))
    assert truncated and not terminated
    with pytest.raises(error.ResetNeeded):
        env.step(0)


def test_step_before_reset_raises():
    with pytest.raises(error.ResetNeeded):
        QuarcEnv(task="general_easy/1").step(0)


@pytest.mark.parametrize("options, fragment", [({"tsk": "general_easy/2"}, "did you mean 'task'"),
                                               ({"seed": 3}, "unknown option 'seed'"),
                                               ({"task": 5}, "task id or a Task")])
def test_unknown_reset_options_are_refused(options, fragment):
    env = _make()
    with pytest.raises(error.Error, match=fragment):
        env.reset(options=options)


@pytest.mark.parametrize("kw, fragment", [({"sim": "symbolc"}, "sim: unknown world 'symbolc'; did you mean 'symbolic'"),
                                          ({"physics": "ful"}, "physics"),
                                          ({"extra_steps": -1}, "extra_steps"),
                                          ({"image_size": (0, 0)}, "image_size"),
                                          ({"render_mode": "ansi"}, "render_mode"),
                                          ({"task": 5}, "task id or a Task")], ids=repr)
def test_bad_constructor_arguments_are_refused(kw, fragment):
    with pytest.raises(error.Error, match=fragment):
        QuarcEnv(**{"task": "general_easy/1", "sim": "symbolic", **kw})


def test_an_env_made_with_a_task_resets_to_a_named_one(builtin):
    env = QuarcEnv(task=builtin.get("distance/1"))
    env.reset()
    env.reset(options={"task": "obstacles/1"})
    assert env.task.id == "obstacles/1"
