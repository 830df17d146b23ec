"""Each skill's effect in the MuJoCo world (fast mode), and the physical outcome of skills
executed although their preconditions fail."""

import math

import pytest

pytest.importorskip("mujoco")

from helpers import bowl, task  # noqa: E402
from sim_helpers import run, without_pull  # noqa: E402

from quarc.world.state import HAND, HOLDER  # noqa: E402


def table():
    return task([
        bowl("red", 0.42, -0.12, "mung beans", 1600),
        bowl("blue", 0.44, 0.13, tofu=True),  # clear of the pulled white bowl after stirring has moved it (up to 2 cm)
        bowl("white", 0.74, -0.12, "red beans", 200),
    ], ["DONE"])


@pytest.fixture(scope="module")
def scenario():
    """One world, every skill in turn; the state after each."""
    from quarc.robot.world import MujocoWorld

    w = MujocoWorld(table(), "fast")
    seen = {"initial": w.state}
    for s in ["grasp_spoon", "move_to_red_bowl", "scoop", "move_to_blue_bowl", "drop_food", "stir", "put_spoon_back",
              "move_to_white_bowl", "pull_bowl_closer", "open_dumbwaiter", "move_to_blue_bowl",
              "put_bowl_into_dumbwaiter", "close_dumbwaiter", "start_dumbwaiter"]:
        o = w.execute(s)
        seen[s if s not in seen else s + "2"] = (o, w.state)
    w.close()
    return seen


def test_initial_state_is_the_task(scenario):
    s = scenario["initial"]
    assert s.spoon == HOLDER and s.load is None and not s.door_open and not s.lift_started
    red = s.bowl("red")
    assert (red.x, red.y) == pytest.approx((0.42, -0.12), abs=0.002) and red.contents == (("mung beans", 133),)
    assert s.bowl("blue").tofu and s.bowl("white").contents == (("red beans", 17),)


def test_grasp_and_move(scenario):
    o, s = scenario["grasp_spoon"]
    assert o.feasible and s.spoon == HAND and s.hand_at is None and not s.spills
    o, s = scenario["move_to_red_bowl"]
    assert o.feasible and s.hand_at == "red"


def test_scoop_carries_balls_of_the_bowl(scenario):
    o, s = scenario["scoop"]
    assert o.feasible and not o.no_effect
    assert s.load is not None and s.load.source == "red" and s.load.topping == "mung beans" and s.load.balls > 0
    assert s.bowl("red").amount_of("mung beans") == 133 - s.load.balls


def test_drop_transfers_into_the_bowl_below(scenario):
    o, s = scenario["drop_food"]
    assert o.feasible and s.load is None and not s.spills
    assert [(t.source, t.target, t.topping) for t in s.transfers] == [("red", "blue", "mung beans")]
    assert s.scoops()[("red", "blue", "mung beans")] == 1


def test_stir_and_put_back(scenario):
    o, s = scenario["stir"]
    assert o.feasible and "stirred" in o.effect and len(s.transfers) == 1 and s.load is None
    # the tray's circles meet the tofu piece and drag its bowl (16 mm here, 3 mm in a bowl of beans)
    before, after = scenario["drop_food"][1].bowl("blue"), s.bowl("blue")
    assert math.hypot(after.x - before.x, after.y - before.y) < 0.025 and not after.knocked
    o, s = scenario["put_spoon_back"]
    assert o.feasible and s.spoon == HOLDER and not s.spills


def test_pull_brings_the_bowl_to_the_staging_spot(scenario):
    o, s = scenario["pull_bowl_closer"]
    w = s.bowl("white")
    assert o.feasible and math.hypot(w.x - 0.58, w.y - 0.01) < 0.015 and not w.knocked
    assert w.contents == (("red beans", 17),) and s.hand_at == "white"


def test_dumbwaiter_sequence(scenario):
    o, s = scenario["open_dumbwaiter"]
    assert o.feasible and s.door_open and s.door_ops == ("open",)
    o, s = scenario["put_bowl_into_dumbwaiter"]
    assert o.feasible and s.dumbwaiter == "blue" and s.bowl("blue").in_dumbwaiter and not s.bowl("blue").knocked
    o, s = scenario["close_dumbwaiter"]
    assert o.feasible and not s.door_open and s.door_ops == ("open", "close")
    o, s = scenario["start_dumbwaiter"]
    assert o.feasible and s.lift_started and s.starts == 1 and s.dumbwaiter == "blue" and not s.spills


# --- skills executed anyway ---------------------------------------------------------------
def test_far_scoop_without_pull_spills(v1):
    r = run(v1.get("distance/1"), without_pull(v1.get("distance/1").answer))
    assert not r["success"] and any("spilled" in x and "too far" in x for x in r["reasons"])


def test_grasp_past_a_blocking_bowl_knocks_it_over(v1):
    r = run(v1.get("obstacles/1"), without_pull(v1.get("obstacles/1").answer))
    assert not r["success"] and any("knocked over" in x and "tool holder" in x for x in r["reasons"])


def test_opening_the_door_into_a_bowl_knocks_it_over(v1):
    r = run(v1.get("obstacles/19"), without_pull(v1.get("obstacles/19").answer))
    assert not r["success"] and any("dumbwaiter door hit it" in x for x in r["reasons"])


def test_carrying_a_bowl_into_the_closed_door_tips_it_over():
    from quarc.robot.world import MujocoWorld

    w = MujocoWorld(table(), "fast")
    w.execute("move_to_blue_bowl")
    o = w.execute("put_bowl_into_dumbwaiter")
    s = w.state
    assert not o.feasible and o.knocked == ("blue",) and s.bowl("blue").knocked and s.dumbwaiter is None
    assert any("closed dumbwaiter door" in sp.cause for sp in s.spills)


def test_spoon_back_with_food_and_drop_without_a_bowl_spill():
    from quarc.robot.world import MujocoWorld

    w = MujocoWorld(table(), "fast")
    for s in ("grasp_spoon", "move_to_red_bowl", "scoop"):
        w.execute(s)
    o = w.execute("put_spoon_back")
    s = w.state
    assert o.spilled and s.spoon == HOLDER and s.load is None
    assert any(sp.where == "beside the tool holder" for sp in s.spills)
    w.reset()
    for sk in ("grasp_spoon", "move_to_red_bowl", "scoop", "start_dumbwaiter"):
        w.execute(sk)
    assert w.state.hand_at is None and w.state.load is not None
    o = w.execute("drop_food")
    assert o.spilled and w.state.load is None
    assert any("no bowl" in sp.cause for sp in w.state.spills)


def test_infeasible_skills_without_a_physical_outcome_do_nothing():
    from quarc.robot.world import MujocoWorld

    w = MujocoWorld(table(), "fast")
    t0 = w.sim.sim_time
    for s in ("scoop", "drop_food", "pull_bowl_closer", "close_dumbwaiter", "move_to_green_bowl", "fly"):
        o = w.execute(s)
        assert o.no_effect and not o.feasible, s
    assert w.sim.sim_time == t0  # the arm did not move
    w.execute("grasp_spoon")
    o = w.execute("open_dumbwaiter")
    assert o.no_effect and "spoon" in o.effect and not w.state.door_open
    assert w.state.door_ops == ("close", "open")  # every attempt is recorded


def test_the_arm_is_commanded_smoothly_along_a_turning_path():
    """Every control sample of a slow turn moves the commanded joints a little: the IK does not
    sit inside its tolerance for a few samples and then jump (the jumps, through the
    computed-torque feed-forward, shook balls off the spoon on the way to a far bowl)."""
    import numpy as np

    from quarc.robot.world import MujocoWorld
    from quarc.skills.common import carry_quat, towards_robot, tray_wp
    from quarc.skills.path import SkillPath

    # full physics, where food rides on the spoon physically (100 Hz commands); no balls, so it is quick
    w = MujocoWorld(task([bowl("red", 0.42, -0.12)], ["DONE"]), "full")
    w.execute("grasp_spoon")
    w.execute("move_to_red_bowl")
    ex = w.executor
    p, _ = w.sim.tray_frame()
    h = towards_robot(float(p[0]), float(p[1]))
    turn = SkillPath("turn", (tray_wp(tuple(float(c) for c in p), carry_quat(h + math.radians(75)), 1.5),))
    qs = []
    ex.run(turn, tick=lambda: qs.append(ex.q_des.copy()), transit=False, smooth=True)
    steps = np.abs(np.diff(np.array(qs), axis=0)).max(axis=1)
    middle = steps[len(steps) // 4: 3 * len(steps) // 4]  # min-jerk timing: the fast half
    assert len(middle) > 40 and middle.min() > 0.0
    assert middle.max() < 1.5 * np.median(middle)
