"""The skill specs on hand-built states: for every skill a feasible case, each precondition that
can fail (with its fix), and what executing it anyway does; the registries behind them."""

import pkgutil
from dataclasses import replace
from importlib import import_module

import pytest

from helpers import bowl, task
from quarc.tasks.skills import KINDS, MOVE_TO_BOWL, kind
from quarc.world.affordance import FINAL, Affordance, Failure
from quarc.world.dynamics import apply
from quarc.world.preconditions import check
from quarc.world.specs import spec_for, specs
from quarc.world.specs.base import SkillSpec
from quarc.world.state import HAND, HOLDER, Load, initial_state

pytestmark = pytest.mark.unit  # pure units: make test-fast

NEAR = bowl("red", 0.45, 0.0, "bubble")  # reachable by everything, in nobody's way
FAR = bowl("white", 0.74, 0.0, "taro balls")  # too far to scoop or stir, close enough to drop into
FARTHER = bowl("white", 0.80, 0.0, "taro balls")  # too far to drop into, close enough to pull
OUT = bowl("white", 0.90, 0.0, "taro balls")  # beyond the hand
EMPTY = bowl("blue", 0.40, 0.20)
BY_HOLDER = bowl("red", 0.36, -0.25, "bubble")  # in the way of the tool holder
BY_DOOR = bowl("green", 0.48, 0.326, tofu=True)  # in the door's sweep
ON_STAGING = bowl("blue", 0.58, -0.05, tofu=True)  # on the staging spot
LOAD = Load("red", "bubble", 30)


def state(*bowls, **kw):
    return replace(initial_state(task(bowls, ["DONE"])), **kw)


def failed(s, skill):
    return [(f.predicate, f.fix) for f in check(s, skill).failures]


# (case, skill, state, failures as (predicate, fix), effect sentence)
CASES = [
    ("grasp", "grasp_spoon", state(NEAR), [], "the spoon is in the gripper"),
    ("grasp held", "grasp_spoon", state(BY_HOLDER, spoon=HAND),
     [("spoon_on_hand", "go on with the next step")], "no effect: the spoon is already in the gripper"),
    ("grasp blocked", "grasp_spoon", state(BY_HOLDER),
     [("obstacle_blocked_holder", "move to the red bowl and pull it closer to the middle of the table first")],
     "the spoon is in the gripper; the arm knocked over the red bowl"),

    ("put back", "put_spoon_back", state(NEAR, spoon=HAND), [], "the spoon is back in the tool holder"),
    ("put back not held", "put_spoon_back", state(BY_HOLDER),
     [("spoon_on_hand", "go on with the next step")], "no effect: the gripper is not holding the spoon"),
    ("put back loaded", "put_spoon_back", state(NEAR, spoon=HAND, load=LOAD),
     [("food_on_hand", "move to a bowl and drop the food first")],
     "the spoon is back in the tool holder; the food on it fell beside the holder"),
    ("put back blocked", "put_spoon_back", state(BY_HOLDER, spoon=HAND),  # pulling needs the gripper empty
     [("obstacle_blocked_holder", f"{FINAL}: choose another skill")],
     "the spoon is back in the tool holder; the arm knocked over the red bowl"),

    ("move", "move_to_red_bowl", state(NEAR), [], "the hand is at the red bowl"),
    ("move no bowl", "move_to_pink_bowl", state(NEAR),
     [("bowl_exists", "no skill can undo this: choose a bowl from the object list")], "no effect: there is no pink bowl on the table"),
    ("move in dumbwaiter", "move_to_red_bowl", state(replace(NEAR)).with_bowl(
        replace(initial_state(task([NEAR], ["DONE"])).bowls[0], in_dumbwaiter=True)),
     [("bowl_exists", "no skill can undo this: choose a bowl on the table")], "no effect: the red bowl is inside the dumbwaiter"),
    ("move knocked", "move_to_red_bowl", state(NEAR).with_bowl(
        replace(initial_state(task([NEAR], ["DONE"])).bowls[0], knocked=True, contents=())),
     [("bowl_exists", "no skill can undo this: choose another bowl")], "no effect: the red bowl has been knocked over"),
    ("move out of reach", "move_to_white_bowl", state(OUT),
     [("reachable", "no skill can undo this: choose another bowl")], "no effect: the white bowl is out of the arm's reach (0.90 m away)"),

    ("scoop", "scoop", state(NEAR, spoon=HAND, hand_at="red"), [], "the spoon holds bubble from the red bowl"),
    ("scoop no spoon", "scoop", state(NEAR, hand_at="red"),
     [("spoon_on_hand", "grasp the spoon first")], "no effect: the gripper is not holding the spoon"),
    ("scoop full spoon", "scoop", state(NEAR, spoon=HAND, hand_at="red", load=LOAD),
     [("food_on_hand", "drop it into a bowl first")], "no effect: the spoon is already full"),
    ("scoop at no bowl", "scoop", state(NEAR, spoon=HAND),
     [("close_to_target", "move to the bowl to scoop from first")], "no effect: the hand is not at a bowl"),
    ("scoop too far", "scoop", state(FAR, spoon=HAND, hand_at="white"),
     [("reachable", "put the spoon back, then move to the white bowl and pull it closer first")],
     "the spoon could not reach into the white bowl and flicked food onto the table"),
    ("scoop empty bowl", "scoop", state(EMPTY, spoon=HAND, hand_at="blue"),
     [("bowl_has_food", "no skill can undo this: choose a bowl with food")], "no effect: the blue bowl is empty"),

    ("stir", "stir", state(NEAR, spoon=HAND, hand_at="red"), [], "the red bowl is stirred"),
    ("stir no spoon", "stir", state(FAR, hand_at="white"),
     [("spoon_on_hand", "grasp the spoon first"), ("reachable", "move to the white bowl and pull it closer first")],
     "no effect: the gripper is not holding the spoon"),
    ("stir loaded", "stir", state(NEAR, spoon=HAND, hand_at="red", load=Load("blue", "mung beans", 12)),
     [("food_on_hand", "drop it into a bowl first")], "the food on the spoon was stirred into the red bowl"),
    ("stir at no bowl", "stir", state(NEAR, spoon=HAND),
     [("close_to_target", "move to the bowl to stir first")], "no effect: the hand is not at a bowl"),
    ("stir too far", "stir", state(FAR, spoon=HAND, hand_at="white"),
     [("reachable", "put the spoon back, then move to the white bowl and pull it closer first")],
     "the spoon could not reach into the white bowl and flicked food onto the table"),
    ("stir empty bowl", "stir", state(EMPTY, spoon=HAND, hand_at="blue"),
     [("bowl_has_food", "no skill can undo this: choose a bowl with food")], "no effect: the blue bowl is empty"),

    ("drop", "drop_food", state(NEAR, EMPTY, spoon=HAND, hand_at="blue", load=LOAD), [],
     "bubble from the red bowl dropped into the blue bowl"),
    ("drop no spoon", "drop_food", state(NEAR, hand_at="red"),
     [("spoon_on_hand", "grasp the spoon first")], "no effect: there is no food on the spoon"),
    ("drop empty spoon", "drop_food", state(NEAR, spoon=HAND, hand_at="red"),
     [("food_on_hand", "scoop food first")], "no effect: there is no food on the spoon"),
    ("drop at no bowl", "drop_food", state(NEAR, spoon=HAND, load=LOAD),
     [("close_to_target", "move to the bowl that should get the food first")], "the food fell onto the table"),
    ("drop too far", "drop_food", state(NEAR, FARTHER, spoon=HAND, hand_at="white", load=LOAD),
     [("reachable", "move to the red bowl, drop the food into it, put the spoon back, open the dumbwaiter, move to "
                    "the red bowl, put it into the dumbwaiter, move to the white bowl, then pull it closer to the middle "
                    "of the table first")],
     "the food landed short of the white bowl"),

    ("pull", "pull_bowl_closer", state(FAR, hand_at="white"), [], "the white bowl is in the middle of the table"),
    ("pull holding", "pull_bowl_closer", state(FAR, spoon=HAND, hand_at="white"),
     [("spoon_on_hand", "put the spoon back first")], "no effect: the gripper holds the spoon and cannot take the rim"),
    ("pull at no bowl", "pull_bowl_closer", state(FAR),
     [("close_to_target", "move to the bowl to pull first")], "no effect: the hand is not at a bowl"),
    ("pull out of reach", "pull_bowl_closer", state(OUT, hand_at="white"),
     [("reachable", "no skill can undo this: choose another bowl")], "no effect: the white bowl is out of reach"),
    ("pull onto a bowl", "pull_bowl_closer", state(FAR, ON_STAGING, hand_at="white"),
     [("staging_free", "open the dumbwaiter, move to the blue bowl, then put it into the dumbwaiter first")],
     "the white bowl is in the middle of the table; it knocked over the blue bowl"),

    ("into dumbwaiter", "put_bowl_into_dumbwaiter", state(NEAR, hand_at="red", door_open=True), [],
     "the red bowl is in the dumbwaiter"),
    ("into holding", "put_bowl_into_dumbwaiter", state(NEAR, spoon=HAND, hand_at="red", door_open=True),
     [("spoon_on_hand", "put the spoon back first")], "no effect: the gripper holds the spoon and cannot take the rim"),
    ("into at no bowl", "put_bowl_into_dumbwaiter", state(NEAR, door_open=True),
     [("close_to_target", "move to the bowl to put into the dumbwaiter first")], "no effect: the hand is not at a bowl"),
    ("into out of reach", "put_bowl_into_dumbwaiter", state(OUT, hand_at="white", door_open=True),
     [("reachable", f"{FINAL}: choose another skill")], "no effect: the white bowl is out of reach"),
    ("into gone up", "put_bowl_into_dumbwaiter", state(NEAR, hand_at="red", door_open=True, lift_started=True),
     [("dumbwaiter_opened", "no skill can undo this: stop here")], "no effect: the dumbwaiter has already gone up"),
    ("into full", "put_bowl_into_dumbwaiter", state(NEAR, hand_at="red", door_open=True, dumbwaiter="green"),
     [("dumbwaiter_opened", "no skill can undo this: start the dumbwaiter")], "no effect: the dumbwaiter already holds the green bowl"),
    ("into closed door", "put_bowl_into_dumbwaiter", state(NEAR, hand_at="red"),
     [("dumbwaiter_opened", "open the dumbwaiter first")], "the red bowl hit the closed door and tipped over"),

    ("open", "open_dumbwaiter", state(NEAR), [], "the dumbwaiter door is open"),
    ("open open", "open_dumbwaiter", state(BY_DOOR, spoon=HAND, door_open=True),
     [("dumbwaiter_opened", "go on with the next step")], "no effect: the door is already open"),
    ("open holding", "open_dumbwaiter", state(NEAR, spoon=HAND),
     [("spoon_on_hand", "put the spoon back first")], "no effect: the gripper holds the spoon and cannot take the handle"),
    ("open into a bowl", "open_dumbwaiter", state(BY_DOOR),
     [("obstacle_blocked_dumbwaiter", "move to the green bowl and pull it closer to the middle of the table first")],
     "the dumbwaiter door is open; it knocked over the green bowl"),

    ("close", "close_dumbwaiter", state(NEAR, door_open=True), [], "the dumbwaiter door is closed"),
    ("close closed", "close_dumbwaiter", state(NEAR, spoon=HAND),
     [("dumbwaiter_opened", "go on with the next step")], "no effect: the door is already closed"),
    ("close holding", "close_dumbwaiter", state(NEAR, spoon=HAND, door_open=True),
     [("spoon_on_hand", "put the spoon back first")], "no effect: the gripper holds the spoon and cannot take the handle"),

    ("start", "start_dumbwaiter", state(NEAR, dumbwaiter="red"), [], "the dumbwaiter went up with the red bowl"),
    ("start empty", "start_dumbwaiter", state(NEAR), [], "the dumbwaiter went up empty"),
    ("start again", "start_dumbwaiter", state(NEAR, lift_started=True, starts=1),
     [("dumbwaiter_opened", "go on with the next step")], "no effect: the dumbwaiter has already been started"),

    ("done", "DONE", state(NEAR, spoon=HAND, load=LOAD), [], "done"),
    ("not a skill", "fly_away", state(NEAR), [("skill", "no skill can undo this: choose a skill from the skill set")],
     "no effect: 'fly_away' is not a skill"),
]


@pytest.mark.parametrize("case, skill, s, failures, effect", CASES, ids=[c[0] for c in CASES])
def test_preconditions_fixes_and_what_executing_does(case, skill, s, failures, effect):
    assert failed(s, skill) == failures
    s2, o = apply(s, skill)
    assert o.feasible == (not failures) and o.effect == effect
    assert o.no_effect == effect.startswith("no effect")
    if o.no_effect:  # nothing changed but the count of door operations and starts
        assert replace(s2, door_ops=s.door_ops, starts=s.starts) == s
    assert o.spilled == (len(s2.spills) > len(s.spills))
    assert set(o.knocked) == set(s2.knocked) - set(s.knocked)


def test_the_state_after_each_feasible_skill():
    s, _ = apply(state(NEAR), "grasp_spoon")
    assert s.spoon == HAND and s.hand_at is None
    s, _ = apply(replace(s, hand_at="red"), "scoop")
    assert s.load == Load("red", "bubble", 40) and s.bowl("red").contents == (("bubble", 1560),)
    s, _ = apply(state(NEAR, EMPTY, spoon=HAND, hand_at="blue", load=LOAD), "drop_food")
    assert s.load is None and s.bowl("blue").contents == (("bubble", 30),) and s.scoops() == {("red", "blue", "bubble"): 1}
    s, _ = apply(state(FAR, hand_at="white"), "pull_bowl_closer")
    assert (s.bowl("white").x, s.bowl("white").y) == (0.58, 0.01) and s.hand_at == "white"
    s, _ = apply(state(NEAR, hand_at="red", door_open=True), "put_bowl_into_dumbwaiter")
    assert s.dumbwaiter == "red" and s.bowl("red").in_dumbwaiter and s.hand_at is None
    s, _ = apply(state(NEAR), "open_dumbwaiter")
    assert s.door_open and s.door_ops == ("open",)
    s, _ = apply(s, "close_dumbwaiter")
    assert not s.door_open and s.door_ops == ("open", "close")
    s, _ = apply(s, "start_dumbwaiter")
    assert s.lift_started and s.starts == 1


def test_what_executing_anyway_leaves_behind():
    s, o = apply(state(BY_HOLDER), "grasp_spoon")
    assert s.spoon == HAND and s.bowl("red").knocked and s.spills[0].cause == "the arm hit it on the way to the tool holder"
    s, o = apply(state(NEAR, spoon=HAND, load=LOAD), "put_spoon_back")
    assert s.spoon == HOLDER and s.load is None and str(s.spills[0]).startswith("30 balls of bubble beside the tool holder")
    s, o = apply(state(FAR, spoon=HAND, hand_at="white"), "scoop")
    assert s.load is None and s.bowl("white").balls == 1560 and s.spills[0].where == "on the table in front of the white bowl"
    s, o = apply(state(NEAR, spoon=HAND, hand_at="red", load=Load("blue", "mung beans", 12)), "stir")
    assert s.load is None and s.bowl("red").amount_of("mung beans") == 12 and s.scoops() == {("blue", "red", "mung beans"): 1}
    s, o = apply(state(NEAR, spoon=HAND, load=LOAD), "drop_food")
    assert s.load is None and not s.transfers and s.spills[0].cause == "food was dropped where there is no bowl"
    s, o = apply(state(NEAR, FARTHER, spoon=HAND, hand_at="white", load=LOAD), "drop_food")
    assert s.load is None and s.spills[0].where == "short of the white bowl"
    s, o = apply(state(FAR, ON_STAGING, hand_at="white"), "pull_bowl_closer")
    assert s.bowl("blue").knocked and s.spills[0].cause == "the pulled white bowl ran into it"
    s, o = apply(state(NEAR, hand_at="red"), "put_bowl_into_dumbwaiter")
    assert s.bowl("red").knocked and s.dumbwaiter is None and s.hand_at is None
    s, o = apply(state(BY_DOOR), "open_dumbwaiter")
    assert s.door_open and s.bowl("green").knocked and s.spills[0].cause == "the dumbwaiter door hit it as it opened"


def test_attempts_count_even_without_effect():
    s, o = apply(state(NEAR, spoon=HAND), "open_dumbwaiter")
    assert o.no_effect and s.door_ops == ("open",)
    s, o = apply(s, "close_dumbwaiter")
    assert o.no_effect and s.door_ops == ("open", "close")
    s, o = apply(state(NEAR, lift_started=True, starts=1), "start_dumbwaiter")
    assert o.no_effect and s.starts == 2


def test_preconditions_that_presuppose_another_are_not_reported_with_it():
    # a spoon in the gripper hides the blocked holder (grasp) and the blocked door (open)
    assert failed(state(BY_HOLDER, spoon=HAND), "grasp_spoon") == [("spoon_on_hand", "go on with the next step")]
    assert failed(state(BY_HOLDER), "put_spoon_back") == [("spoon_on_hand", "go on with the next step")]
    assert [p for p, _ in failed(state(BY_DOOR, spoon=HAND), "open_dumbwaiter")] == [
        "spoon_on_hand", "obstacle_blocked_dumbwaiter"]
    assert failed(state(BY_DOOR, spoon=HAND, door_open=True), "open_dumbwaiter") == [
        ("dumbwaiter_opened", "go on with the next step")]
    # the bowl's reach and food are only asked of a bowl the hand is at; all failures are listed
    assert [p for p, _ in failed(state(EMPTY), "scoop")] == ["spoon_on_hand", "close_to_target"]
    assert [p for p, _ in failed(state(bowl("blue", 0.74, 0.0), spoon=HAND, load=LOAD, hand_at="blue"), "stir")] == [
        "food_on_hand", "reachable", "bowl_has_food"]
    assert [p for p, _ in failed(state(NEAR, spoon=HAND, hand_at="red"), "put_bowl_into_dumbwaiter")] == [
        "spoon_on_hand", "dumbwaiter_opened"]


def test_the_feedback_sentence():
    f = check(state(FAR, spoon=HAND, hand_at="white"), "scoop").failures[0]
    assert str(f) == ("Cannot do scoop because the white bowl is too far to scoop from (0.74 m away); "
                      "put the spoon back, then move to the white bowl and pull it closer first.")
    assert f.bowls == ("white",) and f.to_dict()["message"] == str(f)


def test_apply_takes_an_affordance_already_checked():
    s = state(FAR, EMPTY, hand_at="white")
    assert check(s, "pull_bowl_closer").feasible
    aff = Affordance("pull_bowl_closer", (Failure("pull_bowl_closer", "staging_free", "x", "y", ("blue",)),))
    s2, o = apply(s, "pull_bowl_closer", affordance=aff)
    assert o.affordance is aff and not o.feasible and s2.bowl("blue").knocked  # the given failures count


def test_the_oracle_checks_each_expansion_once(monkeypatch):
    from quarc.planners import oracle
    from quarc.world.goal import goal_for

    t = task([NEAR, EMPTY], ["grasp_spoon", "move_to_red_bowl", "scoop", "move_to_blue_bowl", "drop_food",
                             "put_spoon_back", "DONE"])
    calls = {"asked": 0, "evaluated": 0}
    real_check, real_spec_check = oracle.check, SkillSpec.check

    def asked(*a, **kw):
        calls["asked"] += 1
        return real_check(*a, **kw)

    def evaluated(self, sit):
        calls["evaluated"] += 1
        return real_spec_check(self, sit)

    goal = goal_for(t)
    monkeypatch.setattr(oracle, "check", asked)
    monkeypatch.setattr(SkillSpec, "check", evaluated)
    plan = oracle.search(initial_state(t), goal, t.colors, 9)
    assert plan == list(t.answer[:5]) + ["DONE"]  # the spoon need not go back
    assert calls["asked"] > 20 and calls["evaluated"] == calls["asked"]


# --- the registries -------------------------------------------------------------------------------
def _declared(package: str, attr: str) -> list[str]:
    """The kind each module of ``package`` declares (``SPEC.name`` or ``SKILL``), one per module."""
    pkg = import_module(package)
    out = []
    for m in pkgutil.iter_modules(pkg.__path__):
        value = getattr(import_module(f"{package}.{m.name}"), attr, None)
        if value is not None:
            out.append(value.name if attr == "SPEC" else value)
    return sorted(out)


def test_every_skill_has_exactly_one_spec_and_one_mujoco_module():
    from quarc.skills.registry import implementations

    assert _declared("quarc.world.specs", "SPEC") == sorted(KINDS)
    assert _declared("quarc.skills", "SKILL") == sorted(KINDS)
    assert set(specs()) == set(implementations()) == set(KINDS)
    for k, module in implementations().items():
        assert callable(module.run), k
        assert hasattr(module, "reach_path") == (k in ("scoop", "stir", "drop_food", MOVE_TO_BOWL, "pull_bowl_closer",
                                                       "put_bowl_into_dumbwaiter")), k
    for k, spec in specs().items():
        assert spec.description and spec.ways[0] == "do", k


def test_names_are_looked_up_through_the_vocabulary():
    assert kind("move_to_red_bowl") == kind("move_to_the_red_bowl") == MOVE_TO_BOWL
    assert spec_for("move_to_red_bowl") is specs()[MOVE_TO_BOWL]
    assert spec_for("scoop").name == "scoop" and spec_for("DONE").name == "DONE"
    for name in ("fly_away", "move_to_<color>_bowl", "Scoop", "move_to_red", ""):
        assert kind(name) is None and spec_for(name) is None


def test_skill_modules_use_only_the_skill_context():
    """No skill module reaches into a private attribute of anything (the world, the simulation):
    what a skill may use is :class:`quarc.skills.context.SkillContext`."""
    import ast
    import inspect

    from quarc.skills.registry import implementations

    for k, module in implementations().items():
        tree = ast.parse(inspect.getsource(module))
        private = [n.attr for n in ast.walk(tree)
                   if isinstance(n, ast.Attribute) and n.attr.startswith("_") and not n.attr.startswith("__")]
        assert private == [], (k, private)
        assert list(inspect.signature(module.run).parameters) == ["ctx", "sit", "course"], k
