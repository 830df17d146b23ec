"""Reachability from IK along each skill's path, and blocking from swept geometry, on both sides
of every boundary the v1 answers imply (docs/WORLD.md, section MuJoCo)."""

import math

import pytest

pytest.importorskip("mujoco")

from quarc.world.layout import DEFAULT_LAYOUT  # noqa: E402


@pytest.fixture(scope="module")
def layout():
    from quarc.robot.reach import ik_layout

    return ik_layout()


def at(r, deg):
    a = math.radians(deg)
    return r * math.cos(a), r * math.sin(a)


@pytest.mark.parametrize("deg", [-25, 0, 20])
def test_scoop_and_stir_reach_between_the_v1_boundaries(layout, deg):
    # scooped directly in the v1 / built-in answers: up to 0.613 / 0.663 m; pulled first: from 0.712 m
    for skill in ("scoop", "stir"):
        assert layout.reachable(skill, *at(0.613, deg))
        assert layout.reachable(skill, *at(0.663, deg))
        assert not layout.reachable(skill, *at(0.712, deg))
        assert not layout.reachable(skill, *at(0.76, deg))


@pytest.mark.parametrize("deg", [-25, 0, 20])
def test_drop_reaches_farther_than_scoop(layout, deg):
    assert layout.reachable("drop_food", *at(0.712, deg))  # v1 obstacles/12
    assert layout.reachable("drop_food", *at(0.767, deg))  # built-in spatial_relationship/14
    assert not layout.reachable("drop_food", *at(0.82, deg))


def test_the_drop_is_approached_within_reach_wherever_it_pours(layout):
    """The pose the spoon arrives in above the bowl is not part of the reach check; it must be
    reachable wherever the pour is (tipped up at 15 degrees it was not, from 0.76 m on)."""
    from quarc.skills import drop_food
    from quarc.skills.path import hand_pose

    eng = layout.engine
    cfg = eng.cfg
    checked = 0
    for deg in (-30, 0, 25):
        for r in (0.70, 0.755, 0.77, 0.785):
            x, y = at(r, deg)
            assert layout.reachable("drop_food", x, y)
            hp = hand_pose(drop_food.path(cfg, x, y).waypoints[0], cfg.grip_depth, eng.tray_offset)
            res = eng.ik.solve(eng.ik.rest(hp.pos[0], hp.pos[1]), hp.pos, hp.quat, iters=400)
            assert res.ok, (deg, r, res.pos_err)
            checked += 1
    assert checked == 12
    assert drop_food.approach(*at(0.70, 0))[0] == drop_food.START  # near bowls: tipped up as before


def test_the_hand_alone_reaches_every_bowl_it_moves_to(layout):
    for skill in ("move_to_red_bowl", "pull_bowl_closer", "put_bowl_into_dumbwaiter"):
        assert layout.reachable(skill, *at(0.80, 15))
    assert not layout.reachable("move_to_red_bowl", *at(0.87, 0))


def test_reach_answers_are_cached_and_independent_of_the_y_sign(layout):
    assert layout.reachable("scoop", 0.6, 0.2) == layout.reachable("scoop", 0.6, -0.2)
    n = len(layout.engine._reach)
    layout.reachable("scoop", 0.6, 0.2)
    assert len(layout.engine._reach) == n


def test_holder_blocked_by_the_spoons_swept_path(layout):
    hx, hy = DEFAULT_LAYOUT.holder_xy
    # pulled away in the v1 Collision answers (0.113-0.128 m from the holder) ...
    assert layout.blocks_holder(0.3628, -0.2407) and layout.blocks_holder(0.355, -0.246)
    # ... left in place (0.164 m and more)
    assert not layout.blocks_holder(0.45, -0.20)
    assert not layout.blocks_holder(hx + 0.20, hy + 0.12)
    assert not layout.blocks_holder(0.6, 0.1)


def test_door_blocked_by_its_swept_volume(layout):
    assert layout.blocks_door(0.5, 0.28)  # v1 obstacles/29: pulled away before opening
    assert layout.blocks_door(0.62, 0.30)
    assert not layout.blocks_door(0.58, 0.01)  # the staging spot
    assert not layout.blocks_door(0.36, 0.15)


def test_geometry_agrees_with_the_symbolic_zones_on_every_bowl_of_both_sources(layout, v1, builtin):
    seen = set()
    for ts in (v1, builtin):
        for t in ts.tasks:
            for b in t.bowls:
                seen.add((round(b.x, 3), round(b.y, 3)))
    assert len(seen) > 400
    holder = [p for p in seen if layout.blocks_holder(*p) != DEFAULT_LAYOUT.blocks_holder(*p)]
    assert holder == []
    door = [p for p in seen if layout.blocks_door(*p) != DEFAULT_LAYOUT.blocks_door(*p)]
    # the door's handle and thickness reach 1-2 cm past the quarter disc on the far (+x) side
    assert all(p[0] > DEFAULT_LAYOUT.door_hinge_xy[0] for p in door) and len(door) <= 3


def test_symbolic_replay_with_the_ik_layout_gives_the_same_verdicts(layout, v1, builtin):
    """References succeed and the far / blocked wrong plans fail exactly as with the distances."""
    from quarc.eval.episode import run_episode
    from quarc.eval.replay import normalise_plan
    from quarc.planners.scripted import ScriptedPlanner
    from quarc.world.symbolic import SymbolicWorld
    from sim_helpers import without_pull

    def verdict(t, plan, lay):
        steps, _ = normalise_plan(plan, t.colors)
        w = SymbolicWorld(t, layout=lay)
        return run_episode(t, ScriptedPlanner(steps[:-1]), w, step_limit=len(steps)).verdict

    for ts in (v1, builtin):
        for t in ts.tasks:
            plans = [list(t.answer)] + ([without_pull(t.answer)] if "pull_bowl_closer" in t.answer else [])
            for p in plans:
                a, b = verdict(t, p, DEFAULT_LAYOUT), verdict(t, p, layout)
                assert (a.success, a.reasons) == (b.success, b.reasons), t.id


def test_skill_paths_are_plain_data():
    from quarc.sim.config import DEFAULT_CONFIG as cfg
    from quarc.skills import drop_food, grasp_spoon, open_dumbwaiter, scoop
    from quarc.skills.path import TRAY

    p = scoop.path(cfg, 0.5, 0.1, "red")
    assert p.target == "red" and "capture" in p.events() and p.labels()[:3] == ("above", "dip", "sweep")
    assert all(w.tool == TRAY for w in p.waypoints) and p.duration > 2
    dip = p.waypoints[1].pose.pos
    assert dip[2] < cfg.table_top + 0.025 and math.hypot(dip[0] - 0.5, dip[1] - 0.1) < 0.02
    assert "pour" in drop_food.path(cfg, 0.5, 0.1).events()
    assert grasp_spoon.path(cfg).events() == ("attach_spoon",)
    assert open_dumbwaiter.path(cfg).events() == ("attach_door", "release_door")


def test_one_engine_per_geometry_whatever_the_image_size():
    # worlds built for another observation size must not each compile their own IK model (and
    # start with empty caches); another geometry gets an engine of its own, and a thread keeps
    # a bounded number of them
    import threading
    from dataclasses import replace

    from quarc.robot import reach
    from quarc.sim.config import DEFAULT_CONFIG

    got = {}

    def run():
        a = reach.engine(replace(DEFAULT_CONFIG, width=960, height=540))
        b = reach.engine(replace(DEFAULT_CONFIG, width=640, height=480))
        c = reach.engine(replace(DEFAULT_CONFIG, holder_slide=DEFAULT_CONFIG.holder_slide + 0.01))
        others = [reach.engine(replace(DEFAULT_CONFIG, ball_radius=0.004 + 0.0001 * i))
                  for i in range(reach._ENGINES_PER_THREAD)]
        got.update(a=a, b=b, c=c, kept=len(reach._ENGINES.engines), others=others)

    t = threading.Thread(target=run)  # a thread of its own: the test leaves no engines behind
    t.start()
    t.join()
    assert got["a"] is got["b"]
    assert got["c"] is not got["a"]
    assert got["kept"] == reach._ENGINES_PER_THREAD
    assert len({id(e) for e in got["others"]}) == reach._ENGINES_PER_THREAD
