"""Execution faults in MuJoCo on a tiny scene, one episode per fault, world and physics mode
(``fast`` in the default selection, ``full`` slow): at P = 1 the fault strikes in both worlds,
what it does is read back from the physics (balls back in the bowl, balls on the table, a bowl
short of the staging spot, the spoon still in the holder), the oracle recovers, and in ``fast``
the same seed strikes the same step in the symbolic world and in MuJoCo.

The source bowls hold the suites' usual amount (1600: 133 balls, two and a half layers): from a
thin patch (300: 25 balls in one layer) the ``full``-physics spoon comes up with a single ball,
and half of one ball can neither miss the bowl nor fall back (``drop-miss`` never struck;
``scoop-short`` struck and changed nothing)."""

import math

import pytest

from helpers import bowl, task
from quarc.eval.episode import run_episode
from quarc.planners.oracle import OraclePlanner
from quarc.world.faults import FAULTS, FaultPlan, check_world, untaken
from quarc.world.symbolic import SymbolicWorld
from quarc.world.worlds import WORLDS

pytest.importorskip("mujoco")
from quarc.robot.world import MujocoWorld  # noqa: E402

SRC = bowl("white", 0.45, 0.1, "taro balls", amount=1600)
DST = bowl("purple", 0.45, -0.12, tofu=True)
FAR = bowl("white", 0.76, 0.25, "taro balls", amount=1600)  # scooped only after a pull
ANSWER = ["grasp_spoon", "move_to_white_bowl", "scoop", "move_to_purple_bowl", "drop_food", "put_spoon_back", "DONE"]
CASES = {
    "scoop-empty": ([SRC, DST], ANSWER),
    "scoop-short": ([SRC, DST], ANSWER),
    "drop-miss": ([SRC, DST], ANSWER),
    "grasp-slip": ([SRC, DST], ANSWER),
    "pull-short": ([FAR, DST], ["move_to_white_bowl", "pull_bowl_closer", *ANSWER]),
}


def both_worlds(name, physics="fast"):
    bowls, answer = CASES[name]
    t = task(bowls, answer)
    out = {}
    for world in (SymbolicWorld(t), MujocoWorld(t, physics=physics)):
        states = []
        try:
            ep = run_episode(t, OraclePlanner(), world, faults=FaultPlan({name: 1.0}, 7, t.id),
                             on_step=lambda rec: states.append(world.state))
        finally:
            world.close()
        out[world.name] = (ep, states)
    return out


def test_every_fault_has_a_case():
    assert sorted(CASES) == sorted(FAULTS)


@pytest.mark.parametrize("world,settings", [("symbolic", {}), ("mujoco", {"physics": "fast"}),
                                            ("mujoco", {"physics": "full"})])
def test_the_built_in_worlds_refuse_no_fault_in_any_mode(world, settings):
    # every one strikes there (the test below): --faults refuses none of them before a run
    assert untaken(WORLDS.load(world), FAULTS, settings) == []
    check_world(world, WORLDS.load(world), FAULTS, settings)


def test_the_physics_mode_says_which_faults_mujoco_executes(monkeypatch):
    from quarc.sim.modes import FAST, FULL

    assert MujocoWorld.faults_taken({}) == FAST.faults == FULL.faults == tuple(FAULTS)
    monkeypatch.setattr(FULL, "faults", tuple(n for n in FAULTS if n != "drop-miss"))
    assert untaken(MujocoWorld, FAULTS, {"physics": "full"}) == ["drop-miss"]
    assert untaken(MujocoWorld, FAULTS, {"physics": "fast"}) == []
    with pytest.raises(Exception, match="--faults drop-miss: cannot strike in the mujoco world with physics full"):
        check_world("mujoco", MujocoWorld, ["drop-miss"], {"physics": "full"})


@pytest.mark.parametrize("physics", ["fast", pytest.param("full", marks=pytest.mark.slow)])
@pytest.mark.parametrize("name", sorted(CASES))
def test_a_fault_strikes_alike_in_both_worlds_and_is_physical_in_mujoco(name, physics):
    runs = both_worlds(name, physics)
    for ep, _ in runs.values():
        assert ep.verdict.success, ep.verdict.reasons
        assert [i["fault"] for i in ep.injected] == [name]
    (sym, _), (mj, states) = runs["symbolic"], runs["mujoco"]
    if physics == "fast":  # full: real balls, a scoop may itself come up with fewer, and plans then differ in length
        assert [(i["step"], i["skill"]) for i in sym.injected] == [(i["step"], i["skill"]) for i in mj.injected]
    k = mj.injected[0]["step"] - 1
    after = states[k]
    if name == "scoop-empty":
        assert after.load is None and mj.steps[k].verified == ("the spoon holds 0 balls",)
        assert after.bowl("white").balls == states[k - 1].bowl("white").balls  # everything fell back in
    elif name == "scoop-short":
        full = states[k - 1].bowl("white").balls - after.bowl("white").balls
        assert 1 <= after.load.balls and full == after.load.balls and "came up short" in mj.steps[k].outcome.effect
    elif name == "drop-miss":
        spills = after.spills
        assert spills and all(sp.injected for sp in spills) and "fell on the table" in mj.steps[k].outcome.effect
        assert after.bowl("purple").balls >= 1  # the rest arrived
    elif name == "grasp-slip":
        assert after.spoon == "holder" and mj.steps[k + 1].skill == "grasp_spoon"
    elif name == "pull-short":
        b = after.bowl("white")
        assert math.hypot(b.x - 0.58, b.y - 0.01) > 0.07 and math.hypot(b.x, b.y) < math.hypot(FAR.x, FAR.y) - 0.03
        assert not b.knocked and "stopped short" in mj.steps[k].outcome.effect


@pytest.mark.slow
def test_in_full_physics_a_spoonful_of_one_ball_is_neither_short_nor_partly_missed():
    """From a thin patch (amount 300: 25 balls in one layer) the full-physics spoon comes up with
    one ball: scoop-short and drop-miss find nothing to act on, and neither is recorded."""
    t = task([bowl("white", 0.45, 0.1, "taro balls", amount=300), DST], ANSWER)
    world = MujocoWorld(t, physics="full")
    loads = []
    try:
        ep = run_episode(t, OraclePlanner(), world, faults=FaultPlan({"scoop-short": 1.0, "drop-miss": 1.0}, 7, t.id),
                         on_step=lambda rec: loads.append(world.state.load))
    finally:
        world.close()
    assert ep.verdict.success and ep.injected == []
    k = [s.skill for s in ep.steps].index("scoop")
    assert loads[k].balls == 1 and ep.steps[k].outcome.effect == "the spoon holds taro balls from the white bowl"
