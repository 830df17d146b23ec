"""The MuJoCo world behind the world interface: protocol, reset, determinism, images, video."""

import numpy as np
import pytest

pytest.importorskip("mujoco")

from helpers import bowl, task  # noqa: E402

from quarc.world.interface import World  # noqa: E402

PLAN = ["grasp_spoon", "move_to_red_bowl", "scoop", "move_to_blue_bowl", "drop_food", "put_spoon_back"]


def two_bowls(amount_blue=0):
    return task([bowl("red", 0.42, -0.10, "mung beans", 1600), bowl("blue", 0.45, 0.12, "mung beans", amount_blue)
                 if amount_blue else bowl("blue", 0.45, 0.12)], ["DONE"])


def final_state(physics, plan=PLAN, t=None):
    from quarc.robot.world import MujocoWorld

    w = MujocoWorld(t or two_bowls(), physics)
    for s in plan:
        w.execute(s)
    s = w.state
    w.close()
    return s


def test_the_world_implements_the_interface_and_resets():
    from quarc.robot.world import MujocoWorld

    from quarc.skills.context import SkillContext

    w = MujocoWorld(two_bowls(), "fast")
    assert isinstance(w, World) and w.layout.__class__.__name__ == "IKLayout"
    assert isinstance(w.toolkit, SkillContext)  # what the skills run on
    s0 = w.state
    w.execute("grasp_spoon")
    assert w.state != s0
    assert w.reset() == s0
    assert w.check("scoop").feasible is False
    w.close()


def test_same_task_and_plan_same_final_state_fast():
    a, b = final_state("fast"), final_state("fast")
    assert a == b and a.transfers and not a.spills


def test_same_task_and_plan_same_final_state_full_after_reset():
    from quarc.robot.world import MujocoWorld

    w = MujocoWorld(two_bowls(), "full")
    plan = ["grasp_spoon", "move_to_red_bowl", "scoop", "move_to_blue_bowl", "drop_food"]
    finals = []
    for _ in range(2):
        w.reset()
        for s in plan:
            w.execute(s)
        finals.append(w.state)
    w.close()
    assert finals[0] == finals[1] and finals[0].transfers and not finals[0].spills


def test_rendering_does_not_change_the_physics():
    from quarc.robot.world import MujocoWorld

    w = MujocoWorld(two_bowls(), "fast")
    for s in PLAN:
        w.render(160, 90)
        w.execute(s)
    assert w.state == final_state("fast")
    w.close()


def _project(w, point, width, height):
    from quarc.sim.render import project

    return project(w.sim.m, w.sim.d, w.scene.handles.camera, point, width, height)


def test_render_shows_the_bowl_colours_and_which_bowl_is_fuller():
    from quarc.sim.colors import rgba
    from quarc.robot.world import MujocoWorld

    t = task([bowl("red", 0.42, -0.12, "mung beans", 1600), bowl("blue", 0.45, 0.15, "mung beans", 200)], ["DONE"])
    t = t.__class__(t.id, t.category, t.instruction, t.answer,
                    tuple(b.__class__(b.color, "royalblue" if b.color == "blue" else "firebrick", b.x, b.y, b.tofu, b.toppings)
                          for b in t.bowls))
    w = MujocoWorld(t, "fast")
    img = w.render(960, 540)
    assert img.shape == (540, 960, 3) and img.dtype == np.uint8
    # the inside of each bowl's far wall (it faces the camera) shows the bowl's colour
    def chroma(c):
        c = np.asarray(c, float)
        return c / c.sum()

    colours = {"red": "firebrick", "blue": "royalblue"}
    for b in t.bowls:
        u, v = _project(w, (b.x - 0.055, b.y, w.cfg.table_top + 0.045), 960, 540)
        seen = chroma(img[int(v) - 1:int(v) + 2, int(u) - 1:int(u) + 2].reshape(-1, 3).mean(axis=0) + 1)
        d = {c: np.abs(seen - chroma(np.array(rgba(n)[:3]) * 255 + 1)).max() for c, n in colours.items()}
        assert d[b.color] < 0.08 and d[b.color] == min(d.values()), (b.color, seen, d)

    # more ball-coloured pixels in the fuller bowl (grey balls: the task helper's topping colour)
    ball = np.array(rgba("grey")[:3]) * 255

    def ball_pixels(b):
        u, v = _project(w, (b.x, b.y, w.cfg.table_top + 0.02), 960, 540)
        r = 30
        win = img[int(v) - r:int(v) + r, int(u) - r:int(u) + r].astype(float)
        return int((np.abs(win - ball).max(axis=2) < 40).sum())

    full, less = ball_pixels(t.bowls[0]), ball_pixels(t.bowls[1])
    assert full > 2 * less > 0, (full, less)
    assert w.render().shape == (1080, 1920, 3)  # the paper's size by default
    w.close()


def test_video_of_an_episode(tmp_path):
    from quarc.robot.world import MujocoWorld

    out = tmp_path / "ep.mp4"
    w = MujocoWorld(two_bowls(), "fast", video=str(out), video_fps=10, video_size=(320, 180))
    w.execute("grasp_spoon")
    assert w.stop_video() == str(out)
    w.close()
    import imageio.v2 as imageio

    r = imageio.get_reader(str(out))
    assert r.count_frames() >= 20 and r.get_data(0).shape == (180, 320, 3)


def test_the_goal_is_the_tasks_not_what_the_arm_can_do():
    """A reference step the Panda cannot do (lifting a bowl 0.33 m from its base) fails the
    episode in MuJoCo: the goal comes from the symbolic model, not from the world at hand."""
    from quarc.eval.episode import run_episode
    from quarc.planners.scripted import ScriptedPlanner
    from quarc.robot.world import MujocoWorld
    from quarc.world.symbolic import SymbolicWorld

    answer = ["open_dumbwaiter", "move_to_white_bowl", "put_bowl_into_dumbwaiter", "close_dumbwaiter",
              "start_dumbwaiter", "DONE"]
    t = task([bowl("white", 0.33, 0.0), bowl("red", 0.60, -0.20, "mung beans")], answer,
             instruction="Send the white bowl up in the dumbwaiter.")
    plan = answer[:-1]
    sym = run_episode(t, ScriptedPlanner(plan), SymbolicWorld(t), step_limit=len(answer))
    assert sym.verdict.success
    w = MujocoWorld(t, "fast")
    ep = run_episode(t, ScriptedPlanner(plan), w, step_limit=len(answer))
    w.close()
    assert not ep.verdict.success
    assert any("dumbwaiter" in r for r in ep.verdict.reasons), ep.verdict.reasons
    assert any(s.outcome and s.outcome.no_effect for s in ep.steps)


def test_full_physics_pull_keeps_every_ball_in_the_carried_bowl(v1):
    """A ball at rest on the pile fell asleep while the carried bowl paused, stayed in the air when
    the bowl was lowered and counted as a spill (v1 obstacles/7 and /9 in full physics)."""
    from quarc.robot.world import MujocoWorld

    w = MujocoWorld(v1.get("obstacles/7"), "full", 320, 180)
    for s in ("move_to_purple_bowl", "pull_bowl_closer"):
        w.execute(s)
    s = w.state
    w.close()
    assert not s.spills, s.spills
    assert s.bowl("purple").contents == (("bubble", 133),)


def test_fast_mode_draws_its_balls_without_simulating_them():
    """In ``fast`` mode the balls are not bodies of the simulated model (physics would pay for
    them at every step): they live in a drawn-only model, move with the skills and are rendered
    where they are, on the tray after a scoop."""
    import mujoco

    from quarc.robot.world import MujocoWorld

    w = MujocoWorld(two_bowls(), "fast")
    n = w.sim.n_balls
    assert n > 100 and w.sim.m.nmocap == 1  # the tofu piece only
    assert mujoco.mj_name2id(w.sim.m, mujoco.mjtObj.mjOBJ_BODY, "ball_0") == -1
    assert w.scene.drawn.nmocap == n and w.scene.drawn.nv == 0
    for s in ("grasp_spoon", "move_to_red_bowl", "scoop"):
        w.execute(s)
    assert w.state.load is not None and w.state.load.balls > 0
    img = w.render(960, 540).astype(float)
    ball = np.array(w.scene.drawn.geom_rgba[0][:3]) * 255
    tray, _ = w.sim.tray_frame()
    u, v = _project(w, tray, 960, 540)
    win = img[int(v) - 12:int(v) + 12, int(u) - 12:int(u) + 12]
    assert (np.abs(win - ball).max(axis=2) < 40).sum() > 20  # the spoonful is drawn on the tray
    w.close()


def test_fast_mode_tracks_the_path_with_25_hz_commands():
    """``fast`` mode commands the arm at 25 Hz on 5 ms physics steps, its servo targets ramped
    between the commands: the hand stays within millimetres of where it is sent."""
    from quarc.robot.world import MujocoWorld

    w = MujocoWorld(two_bowls(), "fast")
    assert (w.sim.control_dt, w.sim.m.opt.timestep, w.sim.substeps) == (0.04, 0.005, 8)
    ex, ik, errors = w.executor, w.ik, []
    step = w.sim.step

    def watched(n=None, ramp=None):
        step(n, ramp)
        errors.append(float(np.linalg.norm(ik.fk(ex.q_des)[0] - w.sim.d.site_xpos[w.scene.handles.ee_site])))

    w.sim.step = watched
    for s in ("grasp_spoon", "move_to_red_bowl", "scoop", "move_to_blue_bowl", "drop_food"):
        w.execute(s)
    w.close()
    assert len(errors) > 200 and max(errors) < 0.008 and np.mean(errors) < 0.002, (max(errors), np.mean(errors))


def test_a_closed_renderers_context_serves_the_next_world_with_the_same_pixels(monkeypatch):
    # the GL context (meshes uploaded, offscreen buffers) of a closed world is kept for the next
    # world that draws the same things; its images are those of a context made for it
    from quarc.robot.world import MujocoWorld
    from quarc.sim import render

    a = two_bowls()
    b = task([bowl("red", 0.40, 0.05, "mung beans", 800), bowl("blue", 0.52, -0.15)], ["DONE"])
    three = task([bowl("red", 0.40, 0.05), bowl("blue", 0.52, -0.15), bowl("green", 0.6, 0.2)], ["DONE"])

    def image(t, pool_size):
        monkeypatch.setattr(render, "POOL_SIZE", pool_size)
        w = MujocoWorld(t, "fast")
        img = w.render(320, 180)
        w.close()
        return img, w

    render.free_pool()
    fresh_b, _ = image(b, 0)
    fresh_three, _ = image(three, 0)
    assert render.pooled() == []  # nothing kept without a pool
    image(a, 4)
    assert len(render.pooled()) == 1
    kept = render.pooled()[0][1]
    pooled_b, wb = image(b, 4)
    assert render.pooled()[0][1] is kept  # b drew with a's context, and gave it back
    assert np.array_equal(pooled_b, fresh_b)
    assert render.render_signature(wb.sim.m) == render.pooled()[0][0]
    # a scene of three bowls has other geoms, so its meshes' collision trees lie elsewhere in
    # the model's arrays, and the same meshes: it draws with the kept context, with a new
    # context's pixels
    w3 = MujocoWorld(three, "fast")
    assert not np.array_equal(w3.sim.m.mesh_bvhadr, wb.sim.m.mesh_bvhadr)
    assert render.render_signature(w3.sim.m) == render.pooled()[0][0]
    assert np.array_equal(w3.render(320, 180), fresh_three)
    assert w3.renderer.last_context is kept
    # an open world gives its context back after each frame
    assert not w3.renderer.holds_context and render.pooled()[0][1] is kept
    # a scene with other meshes, planes or extent does not draw with it
    m = w3.sim.m
    for field, change in (("mesh_vert", 1.01), ("geom_size", 1.01)):
        before = render.render_signature(m)
        original = getattr(m, field).copy()
        getattr(m, field)[:] *= change
        assert render.render_signature(m) != before, field
        getattr(m, field)[:] = original
        assert render.render_signature(m) == before, field  # (the meshes' digest kept, found by comparing)
    w3.close()
    # the pool is bounded
    monkeypatch.setattr(render, "POOL_SIZE", 1)
    image(a, 1)
    assert len(render.pooled()) == 1
    render.free_pool()
    assert render.pooled() == []


def test_a_pooled_context_moves_to_another_thread():
    # a GL context is current in one thread at a time: closing a world releases it, so that an
    # episode in another thread can draw with it
    import threading

    from quarc.robot.world import MujocoWorld
    from quarc.sim import render

    render.free_pool()
    images, errors = [], []

    def episode(t):
        try:
            w = MujocoWorld(t, "fast")
            images.append(w.render(320, 180))
            w.close()
        except Exception as e:  # reported below
            errors.append(e)

    for t in (two_bowls(), two_bowls(400), two_bowls()):
        th = threading.Thread(target=episode, args=(t,))
        th.start()
        th.join()
    assert not errors and len(images) == 3 and len(render.pooled()) == 1
    assert np.array_equal(images[0], images[2]) and not np.array_equal(images[0], images[1])
    render.free_pool()


def test_the_observation_png_holds_exactly_the_rendered_pixels():
    import io

    from PIL import Image

    from quarc.planners.base import encode_png
    from quarc.robot.world import MujocoWorld

    w = MujocoWorld(two_bowls(400), "fast")
    rendered = [w.render(961, 541), w.render(64, 36)]
    w.close()
    noise = np.random.default_rng(0).integers(0, 256, (37, 53, 3), dtype=np.uint8)
    for rgb in rendered + [noise, noise[::-1]]:  # odd sizes, noise, a view with negative strides
        png = encode_png(rgb)
        assert png[:8] == b"\x89PNG\r\n\x1a\n"
        back = Image.open(io.BytesIO(png))
        assert back.mode == "RGB" and np.array_equal(np.asarray(back), rgb)


def test_every_observation_of_episodes_on_kept_contexts_decodes_to_a_new_contexts_pixels(monkeypatch, builtin):
    """Episodes of several layouts (each scene its own extent) run one after another, as an eval
    does, so that each draws with the context the one before it kept: every step's observation
    PNG decodes to the pixels that the same step gives with a context made for its world."""
    import io

    from PIL import Image

    from quarc.eval.episode import run_episode
    from quarc.planners import create
    from quarc.robot.world import MujocoWorld
    from quarc.sim import render

    tasks = [builtin.get(i) for i in ("general_easy/1", "obstacles/1", "spatial_relationship/1")]
    assert len({len(t.bowls) for t in tasks} | {t.bowls[0].x for t in tasks}) > 2

    def observations(pool_size):
        monkeypatch.setattr(render, "POOL_SIZE", pool_size)
        render.free_pool()
        frames, contexts = [], []
        for t in tasks:
            w = MujocoWorld(t, "fast")
            pngs = []
            run_episode(t, create("oracle"), w, image_size=(480, 270), image_sink=lambda s, png: pngs.append(png))
            contexts.append(w.renderer.last_context)
            w.close()
            frames.append([np.asarray(Image.open(io.BytesIO(p)).convert("RGB")) for p in pngs])
        return frames, contexts

    new, _ = observations(0)
    kept, contexts = observations(4)
    assert contexts[1] is contexts[0] and contexts[2] is contexts[0]  # each episode drew with the first's context
    assert [len(f) for f in kept] == [len(f) for f in new] and all(len(f) > 2 for f in new)
    for a, b in zip(kept, new):
        for x, y in zip(a, b):
            assert x.shape == (270, 480, 3) and np.array_equal(x, y)
    render.free_pool()
