"""The judge on plans a person would call right or wrong, on both task sources."""

import pytest

from quarc.eval.episode import run_episode
from quarc.eval.replay import replay
from quarc.planners.scripted import ScriptedPlanner
from quarc.world.goal import named_scoops

pytestmark = pytest.mark.unit  # pure units: make test-fast


def verdict(ts, tid, plan):
    ep, _ = replay(ts.get(tid), plan)
    return ep.verdict


def first(ts, cat, pred=lambda t: True):
    return next(t for t in ts.tasks if t.category.key == cat and pred(t))


def without_pull(answer):
    a = list(answer)
    i = a.index("pull_bowl_closer")
    return a[: i - 1] + a[i + 1:]


def swap_source(answer, old, new):
    return [f"move_to_{new}_bowl" if s == f"move_to_{old}_bowl" else s for s in answer]


def test_named_scoops():
    assert named_scoops("Place two scoops of bubble to the bowl") == 2
    assert named_scoops("in one scoop, grabbing as many as possible") == 1
    assert named_scoops("Scoop kidney beans to the bowl once.") == 1
    assert named_scoops("Put a spoonful of beans in") == 1
    assert named_scoops("Place some purple sweet potato balls") is None
    assert named_scoops("Scoop the toppings from the fuller bowl") is None
    assert named_scoops("Put it into the dumbwaiter after you finish scooping.") is None


# --- v1 -------------------------------------------------------------------------------------
def test_v1_every_reference_succeeds(v1):
    for t in v1.tasks:
        v = verdict(v1, t.id, t.answer)
        assert v.success, (t.id, v.reasons)


def test_v1_far_bowl_without_pull(v1):
    v = verdict(v1, "distance/1", without_pull(v1.get("distance/1").answer))
    assert not v.success and any("spilled" in r and "too far" in r for r in v.reasons)


def test_v1_grasp_past_blocking_bowl(v1):
    v = verdict(v1, "obstacles/1", without_pull(v1.get("obstacles/1").answer))
    assert not v.success and any("knocked over" in r and "tool holder" in r for r in v.reasons)


def test_v1_door_into_bowl(v1):
    v = verdict(v1, "obstacles/19", without_pull(v1.get("obstacles/19").answer))
    assert not v.success and any("dumbwaiter door hit it" in r for r in v.reasons)


def test_v1_less_full_bowl(v1):
    plan = swap_source(v1.get("amount_ambiguity/1").answer, "blue", "green")
    v = verdict(v1, "amount_ambiguity/1", plan)
    assert not v.success
    assert any("did not ask for" in r and "green" in r for r in v.reasons)
    assert any("needed 1 scoop" in r and "blue" in r for r in v.reasons)


def test_v1_wrong_bowl_for_a_spatial_phrase(v1):
    # "the bowl near the blue bowl" is purple; yellow is farther from it
    plan = swap_source(v1.get("spatial_relationship/7").answer, "purple", "yellow")
    v = verdict(v1, "spatial_relationship/7", plan)
    assert not v.success and any("yellow" in r for r in v.reasons)


def test_v1_one_scoop_where_two_were_asked(v1):
    a = list(v1.get("general_easy/1").answer)
    plan = a[:5] + a[9:]
    v = verdict(v1, "general_easy/1", plan)
    assert not v.success and any("needed 2 scoops" in r and "got 1" in r for r in v.reasons)


def test_v1_three_scoops_where_two_were_asked(v1):
    a = list(v1.get("general_easy/1").answer)
    plan = a[:9] + a[5:9] + a[9:]
    v = verdict(v1, "general_easy/1", plan)
    assert not v.success and any("asks for 2" in r for r in v.reasons)


def test_v1_extra_scoops_are_fine_when_the_amount_is_open(v1):
    a = list(v1.get("general_easy/4").answer)  # "Place some purple sweet potato balls ..."
    plan = a[:5] + a[1:5] + ["DONE"]  # two scoops, spoon left in hand: 10 steps, the limit
    assert verdict(v1, "general_easy/4", plan).success


def test_v1_unasked_door_operations(v1):
    a = list(v1.get("general_easy/4").answer)
    v = verdict(v1, "general_easy/4", a[:-1] + ["open_dumbwaiter", "close_dumbwaiter", "DONE"])
    assert not v.success
    assert any("opened the dumbwaiter door" in r for r in v.reasons)
    assert any("closed the dumbwaiter door" in r for r in v.reasons)
    v = verdict(v1, "general_easy/4", a[:-1] + ["close_dumbwaiter", "DONE"])  # closing a closed door
    assert not v.success and any("closed the dumbwaiter door" in r for r in v.reasons)


def test_v1_extra_steps(v1):
    a = list(v1.get("general_easy/4").answer)
    idle = ["move_to_white_bowl", "move_to_purple_bowl", "move_to_white_bowl", "move_to_purple_bowl"]
    assert verdict(v1, "general_easy/4", a[:-1] + idle[:3] + ["DONE"]).success
    v = verdict(v1, "general_easy/4", a[:-1] + idle + ["DONE"])
    assert not v.success and any("at most 7 + 3 = 10" in r for r in v.reasons)


def test_v1_another_order_succeeds(v1):
    # obstacles/19: scoop into the green bowl first, pull it out of the door's way afterwards
    plan = ["grasp_spoon", "move_to_blue_bowl", "scoop", "move_to_green_bowl", "drop_food", "put_spoon_back",
            "move_to_green_bowl", "pull_bowl_closer", "open_dumbwaiter", "move_to_green_bowl",
            "put_bowl_into_dumbwaiter", "close_dumbwaiter", "start_dumbwaiter", "DONE"]
    assert verdict(v1, "obstacles/19", plan).success


def test_v1_instruction_and_reference_disagree_both_accepted(v1):
    # general_easy/13 asks for "a scoop" but its reference makes two
    a = list(v1.get("general_easy/13").answer)
    assert verdict(v1, "general_easy/13", a).success
    assert verdict(v1, "general_easy/13", a[:5] + a[9:]).success


def test_food_left_on_the_spoon_fails(v1):
    a = list(v1.get("general_easy/4").answer)
    v = verdict(v1, "general_easy/4", a[:5] + ["move_to_white_bowl", "scoop", "DONE"])
    assert not v.success and any("still on the spoon" in r for r in v.reasons)


def test_no_done_within_the_step_limit_fails(v1):
    t = v1.get("general_easy/4")
    looping = ScriptedPlanner(["move_to_white_bowl", "move_to_purple_bowl"] * 20)
    ep = run_episode(t, looping)
    assert not ep.done and ep.verdict.steps == t.reference_steps + 3
    assert any("before the planner chose DONE" in r for r in ep.verdict.reasons)


# --- built-in suite -------------------------------------------------------------------------
def test_builtin_every_reference_succeeds(builtin):
    for t in builtin.tasks:
        assert verdict(builtin, t.id, t.answer).success, t.id


def test_builtin_far_bowl_without_pull(builtin):
    t = first(builtin, "distance")
    v = verdict(builtin, t.id, without_pull(t.answer))
    assert not v.success and any("too far" in r for r in v.reasons)


def test_builtin_grasp_past_blocking_bowl(builtin):
    t = first(builtin, "obstacles", lambda t: "open_dumbwaiter" not in t.answer)
    v = verdict(builtin, t.id, without_pull(t.answer))
    assert not v.success and any("tool holder" in r for r in v.reasons)


def test_builtin_door_into_bowl(builtin):
    t = first(builtin, "obstacles", lambda t: "open_dumbwaiter" in t.answer)
    v = verdict(builtin, t.id, without_pull(t.answer))
    assert not v.success and any("dumbwaiter door hit it" in r for r in v.reasons)


def test_builtin_less_full_bowl(builtin):
    t = first(builtin, "amount_ambiguity")
    src = next(s for s in t.answer if s.startswith("move_to_"))[8:-5]
    low = min((b for b in t.bowls if b.toppings), key=lambda b: b.amount).color
    v = verdict(builtin, t.id, swap_source(t.answer, src, low))
    assert not v.success and any("did not ask for" in r for r in v.reasons)


def test_builtin_wrong_bowl_for_a_spatial_phrase(builtin):
    for t in [t for t in builtin.tasks if t.category.key == "spatial_relationship"][:10]:
        src = next(s for s in t.answer if s.startswith("move_to_"))[8:-5]
        srcb = t.bowl(src)
        others = [b for b in t.bowls if b.toppings and b.color != src and b.toppings[0].name == srcb.toppings[0].name]
        if not others:
            continue
        v = verdict(builtin, t.id, swap_source(t.answer, src, others[0].color))
        assert not v.success, t.id


@pytest.mark.parametrize("n", [2, 3])
def test_builtin_too_few_scoops(builtin, n):
    t = first(builtin, "general_easy", lambda t: named_scoops(t.instruction) == n and "open_dumbwaiter" not in t.answer)
    a = list(t.answer)
    v = verdict(builtin, t.id, a[:5] + a[-2:])
    assert not v.success and any(f"needed {n} scoops" in r for r in v.reasons)


def test_builtin_unasked_door_and_extra_steps(builtin):
    t = first(builtin, "general_easy", lambda t: "open_dumbwaiter" not in t.answer)
    a = list(t.answer)
    v = verdict(builtin, t.id, a[:-1] + ["open_dumbwaiter", "DONE"])
    assert not v.success and any("opened the dumbwaiter door" in r for r in v.reasons)
    m = [f"move_to_{c}_bowl" for c in t.colors]
    idle = (m * 4)[:4] if len(m) > 1 else m * 4
    assert verdict(builtin, t.id, a[:-1] + idle[:3] + ["DONE"]).success
    assert not verdict(builtin, t.id, a[:-1] + idle + ["DONE"]).success
