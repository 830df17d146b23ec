"""Model-free planners closed loop: the reference, the oracle, the registry, determinism."""

import pytest

from quarc.errors import UnknownNameError
from quarc.eval.episode import run_episode
from quarc.planners import create, names
from quarc.planners.base import Decision, Planner


@pytest.mark.parametrize("source", ["v1", "builtin"])
def test_oracle_solves_every_task_within_the_reference_length(request, source):
    ts = request.getfixturevalue(source)
    oracle = create("oracle")
    for t in ts.tasks:
        ep = run_episode(t, oracle)
        assert ep.verdict.success, (t.id, ep.verdict.reasons)
        assert ep.verdict.steps <= t.reference_steps, t.id
        assert all(s.outcome.feasible for s in ep.steps if s.outcome), t.id


def test_reference_planner_replays_the_answer(builtin):
    t = builtin.tasks[0]
    ep = run_episode(t, create("reference"))
    assert ep.plan == list(t.answer) and ep.verdict.success and ep.done


def test_registry_lists_and_suggests():
    assert {"reference", "oracle"} <= set(names())
    with pytest.raises(UnknownNameError, match="did you mean 'oracle'"):
        create("orcale")


def test_same_task_same_plan_same_result(v1):
    t = v1.get("obstacles/19")
    a = run_episode(t, create("oracle"))
    b = run_episode(t, create("oracle"))
    assert a.plan == b.plan and a.verdict == b.verdict
    from quarc.world.symbolic import SymbolicWorld

    w1, w2 = SymbolicWorld(t), SymbolicWorld(t)
    for s in t.answer[:-1]:
        w1.execute(s)
        w2.execute(s)
    assert w1.state == w2.state


class Exploding(Planner):
    name = "exploding"

    def act(self, obs):
        if obs.step == 3:
            raise RuntimeError("model server went away")
        return Decision("grasp_spoon" if obs.step == 1 else "move_to_blue_bowl")


def test_a_planner_that_raises_is_a_recorded_failure(v1):
    ep = run_episode(v1.get("general_easy/1"), Exploding())
    assert not ep.verdict.success and ep.error and "model server went away" in ep.verdict.reasons[0]
    assert ep.plan == ["grasp_spoon", "move_to_blue_bowl"]
