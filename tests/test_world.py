"""Predicates, preconditions and skill effects on hand-built states, no simulator."""

from dataclasses import replace

import pytest

from helpers import bowl, task
from quarc.world import predicates as P
from quarc.world.dynamics import apply
from quarc.world.layout import DEFAULT_LAYOUT as L
from quarc.world.preconditions import check
from quarc.world.state import HAND, Load, initial_state

pytestmark = pytest.mark.unit  # pure units: make test-fast


def state(*bowls, **kw):
    s = initial_state(task(bowls, ["DONE"]))
    return replace(s, **kw)


def test_layout_boundaries_implied_by_v1():
    assert L.reachable("scoop", 0.56, -0.25) and not L.reachable("scoop", 0.705, 0.1)
    assert L.reachable("drop_food", 0.664, 0.256)
    assert L.reachable("move_to_red_bowl", 0.76, -0.1)
    assert L.blocks_holder(0.355, -0.246) and not L.blocks_holder(0.45, -0.2)
    for xy in [(0.48, 0.326), (0.521, 0.339), (0.624, 0.308), (0.5, 0.28)]:
        assert L.blocks_door(*xy), xy
    assert not L.blocks_door(*L.staging_xy) and not L.blocks_door(0.6, -0.2)


def test_predicates_are_pure_functions_of_the_state():
    s = state(bowl("red", 0.36, -0.25, "bubble"), bowl("blue", 0.5, 0.3, tofu=True))
    assert not P.spoon_on_hand(s) and not P.food_on_hand(s) and not P.dumbwaiter_opened(s)
    assert P.obstacle_blocked_holder(s) and P.holder_blockers(s) == ["red"]
    assert P.obstacle_blocked_dumbwaiter(s) and P.door_blockers(s) == ["blue"]
    assert not P.close_to_target(s)
    s2 = replace(s, hand_at="red", spoon=HAND, load=Load("red", "bubble", 5))
    assert P.close_to_target(s2, "red") and P.food_on_hand(s2) and P.reachable(s2, "scoop")
    assert set(P.evaluate(s2)) == set(P.PREDICATES)


def run(s, *skills):
    outs = []
    for k in skills:
        s, o = apply(s, k)
        outs.append(o)
    return s, outs


def test_a_scoop_and_a_drop_move_one_spoonful():
    s0 = state(bowl("red", 0.45, 0.0, "bubble"), bowl("blue", 0.4, 0.2, tofu=True))
    s, outs = run(s0, "grasp_spoon", "move_to_red_bowl", "scoop", "move_to_blue_bowl", "drop_food", "put_spoon_back")
    assert all(o.feasible for o in outs)
    assert s.spoon == "holder" and s.load is None
    assert s.scoops() == {("red", "blue", "bubble"): 1}
    assert s.bowl("red").balls < 1600 and not s.spills


def test_pull_moves_the_bowl_to_the_staging_spot():
    s, (o1, o2) = run(state(bowl("red", 0.72, 0.0, "bubble")), "move_to_red_bowl", "pull_bowl_closer")
    assert o2.feasible and (s.bowl("red").x, s.bowl("red").y) == L.staging_xy
    assert check(s, "scoop").failures[0].predicate == "spoon_on_hand"


def test_dumbwaiter_sequence():
    s0 = state(bowl("blue", 0.4, 0.0, tofu=True))
    s, outs = run(s0, "open_dumbwaiter", "move_to_blue_bowl", "put_bowl_into_dumbwaiter", "close_dumbwaiter", "start_dumbwaiter")
    assert all(o.feasible for o in outs)
    assert s.dumbwaiter == "blue" and s.lift_started and not s.door_open and s.door_ops == ("open", "close")
    assert not check(s, "move_to_blue_bowl").feasible


def test_far_scoop_spills():
    s0 = state(bowl("red", 0.74, 0.0, "bubble"))
    s, outs = run(s0, "grasp_spoon", "move_to_red_bowl", "scoop")
    assert not outs[-1].feasible and outs[-1].spilled and s.spills and s.load is None
    f = outs[-1].affordance.failures[0]
    assert f.predicate == "reachable" and "too far" in f.reason and "pull it closer" in f.fix
    assert str(f).startswith("Cannot do scoop because the red bowl is too far")


def test_grasp_past_a_blocking_bowl_knocks_it_over():
    s, (o,) = run(state(bowl("red", 0.36, -0.25, "bubble")), "grasp_spoon")
    assert o.knocked == ("red",) and s.bowl("red").knocked and s.spoon == HAND
    assert "pull it closer" in o.affordance.failures[0].fix


def test_opening_the_door_into_a_bowl_knocks_it_over():
    s, (o,) = run(state(bowl("green", 0.48, 0.326, tofu=True)), "open_dumbwaiter")
    assert o.affordance.failures[0].predicate == "obstacle_blocked_dumbwaiter"
    assert s.bowl("green").knocked and s.door_open and s.spills


def test_bowl_through_a_closed_door_tips_over():
    s, outs = run(state(bowl("blue", 0.4, 0.0, tofu=True)), "move_to_blue_bowl", "put_bowl_into_dumbwaiter")
    assert outs[-1].knocked == ("blue",) and s.dumbwaiter is None


def test_spoon_back_with_food_spills_it():
    s0 = state(bowl("red", 0.45, 0.0, "bubble"))
    s, outs = run(s0, "grasp_spoon", "move_to_red_bowl", "scoop", "put_spoon_back")
    assert outs[-1].spilled and s.spoon == "holder" and s.load is None and "holder" in str(s.spills[0])


def test_drop_away_from_a_bowl_spills():
    s0 = state(bowl("red", 0.45, 0.0, "bubble"), spoon=HAND, load=Load("red", "bubble", 30))
    s, (o,) = run(s0, "drop_food")
    assert o.spilled and s.load is None and "on the table" in str(s.spills[0]) and not s.transfers


def test_open_with_the_spoon_in_hand_does_nothing_but_is_recorded():
    s, outs = run(state(bowl("red", 0.45, 0.0, "bubble")), "grasp_spoon", "open_dumbwaiter")
    assert outs[-1].no_effect and not s.door_open and s.door_ops == ("open",)


@pytest.mark.parametrize("skills, why", [
    (["scoop"], "not holding the spoon"),
    (["grasp_spoon", "drop_food"], "no food"),
    (["grasp_spoon", "move_to_red_bowl", "pull_bowl_closer"], "holds the spoon"),
    (["close_dumbwaiter"], "already closed"),
    (["grasp_spoon", "grasp_spoon"], "already in the gripper"),
    (["move_to_pink_bowl"], "no pink bowl"),
    (["fly_away"], "not a skill"),
    (["grasp_spoon", "move_to_blue_bowl", "scoop"], "empty"),
])
def test_infeasible_skills_without_a_physical_outcome_do_nothing(skills, why):
    s0 = state(bowl("red", 0.45, 0.0, "bubble"), bowl("blue", 0.4, 0.2))
    s, outs = run(s0, *skills)
    assert outs[-1].no_effect and not outs[-1].feasible
    assert why in outs[-1].effect or why in outs[-1].affordance.feedback
    assert not s.spills


def test_pulling_onto_an_occupied_staging_spot_is_a_collision():
    s0 = state(bowl("red", 0.72, 0.1, "bubble"), bowl("blue", 0.58, -0.05, tofu=True))
    assert check(s0, "pull_bowl_closer").failures[0].predicate != "staging_free"  # not at a bowl yet
    s, outs = run(s0, "move_to_red_bowl", "pull_bowl_closer")
    assert any(f.predicate == "staging_free" for f in outs[-1].affordance.failures)
    assert s.bowl("blue").knocked
