"""Scene building from small pieces: tiny scenes, the ball scale, piles, handles, colours."""

import math
import subprocess
import sys

import pytest

pytest.importorskip("mujoco")

from helpers import bowl, task  # noqa: E402

from quarc.sim.config import DEFAULT_CONFIG as CFG  # noqa: E402
from quarc.sim.config import ball_count  # noqa: E402


def test_ball_scale_makes_amounts_visibly_different():
    assert ball_count(0) == 0
    assert ball_count(20) == 3  # "only a few"
    assert ball_count(200) == 17
    assert ball_count(1600) == 133
    assert ball_count(1600) > 6 * ball_count(200)
    assert ball_count(100000) == 160


def test_pile_fills_from_the_floor_and_the_middle():
    from quarc.sim.piles import pile, slots

    few = pile(CFG.bowl, CFG.ball_radius, 3)
    assert all(math.hypot(x, y) < 0.015 for x, y, _ in few)
    assert len({round(z, 4) for _, _, z in few}) == 1  # all on the floor
    full = pile(CFG.bowl, CFG.ball_radius, 133)
    layers = sorted({round(z, 4) for _, _, z in full})
    assert len(layers) == 3 and layers[0] < 0.02 and layers[-1] < CFG.bowl.height
    for x, y, z in slots(CFG.bowl, CFG.ball_radius):
        assert math.hypot(x, y) + CFG.ball_radius <= CFG.bowl.inner_radius(z) + 1e-9


def test_a_table_and_one_bowl_hold_their_balls():
    """The smallest scene: a table and one full bowl, balls simulated; they stay in the bowl."""
    import mujoco

    from quarc.sim.modes import FULL
    from quarc.sim.scene import scene_spec

    b = bowl("red", 0.5, 0.0, "mung beans", 200)
    spec, topping, origin = scene_spec([b], FULL, CFG, robot=False, holder=False, dumbwaiter=False)
    m = spec.compile()
    d = mujoco.MjData(m)
    assert len(topping) == ball_count(200) and set(origin) == {"red"}
    mujoco.mj_step(m, d, nstep=250)  # half a second
    body = m.body("bowl_red").id
    assert d.xmat[body][8] > 0.999  # upright
    for i in range(len(topping)):
        p = d.xpos[m.body(f"ball_{i}").id]
        assert math.hypot(p[0] - 0.5, p[1]) < CFG.bowl.rim_radius
        assert CFG.table_top < p[2] < CFG.table_top + CFG.bowl.height


def test_the_robot_alone_forward_and_inverse_kinematics():
    from quarc.sim.ik import ArmIK
    from quarc.sim.frames import hand_down

    ik = ArmIK(CFG)
    target = (0.45, 0.1, CFG.table_top + 0.2)
    r = ik.solve(ik.rest(0.45, 0.1), target, hand_down(0.3), iters=200)
    assert r.ok and r.pos_err < 0.002
    p, R = ik.fk(r.q)
    assert math.dist(p, target) < 0.002 and R[2, 2] < -0.99  # pointing down
    assert all(lo <= q <= hi for q, lo, hi in zip(r.q, ik.lo, ik.hi))


def test_full_scene_names_resolve_once():
    from quarc.sim.handles import NameNotFound
    from quarc.sim.modes import FAST, physics_mode
    from quarc.sim.scene import build_scene

    t = task([bowl("red", 0.45, -0.1, "red beans"), bowl("blue", 0.45, 0.12, tofu=True)], ["DONE"])
    sc = build_scene(t, physics_mode("fast"))
    h = sc.handles
    assert [b.color for b in h.bowls] == ["red", "blue"] and h.bowls[1].tofu
    assert len(sc.balls.topping) == ball_count(1600) == len(h.ball_mocap)
    with pytest.raises(NameNotFound, match="there are: red, blue"):
        h.bowl("green")
    from quarc.sim.handles import resolve

    with pytest.raises(NameNotFound, match="no body named 'bowl_green'.*bowl_red"):
        resolve(sc.model, (("green", False),), 0, FAST)
    with pytest.raises(Exception, match="physics mode 'medium'"):
        physics_mode("medium")


def test_colours_are_the_task_files_names():
    from quarc.sim.colors import rgba

    assert rgba("cornflowerblue")[:3] == pytest.approx([100 / 255, 149 / 255, 237 / 255])
    assert rgba("darkgoldenrod")[:3] == pytest.approx([184 / 255, 134 / 255, 11 / 255])
    assert rgba("no such colour") == [0.5, 0.5, 0.5, 1.0]


def test_panda_assets_come_from_the_installed_package():
    from quarc.sim.assets import franka_dir, panda_xml

    d = franka_dir()
    assert "gymnasium_robotics" in str(d) and (d / "chain.xml").is_file()
    assert str(d / "meshes") in panda_xml()


def test_importing_the_commands_is_cheap():
    code = "import sys, quarc.apps.sim_commands, quarc.skills.path, quarc.skills.scoop; print(sorted(m for m in ('mujoco','numpy') if m in sys.modules))"
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert p.stdout.strip() == "[]", p.stderr


def test_the_physics_mode_is_named_only_where_it_is_chosen():
    """The simulator asks the mode's strategy object (quarc.sim.modes) what differs; no other
    module of quarc.sim or quarc.robot names a mode to test it."""
    import ast
    from pathlib import Path

    root = Path(__file__).resolve().parent.parent / "quarc"
    named = []
    for path in sorted([*(root / "sim").glob("*.py"), *(root / "robot").glob("*.py")]):
        if path.name == "modes.py":
            continue
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Constant) and node.value in ("fast", "full"):
                named.append(f"{path.name}:{node.lineno}")
            if isinstance(node, ast.Attribute) and node.attr in ("fast", "physics") and isinstance(node.ctx, ast.Load):
                named.append(f"{path.name}:{node.lineno} .{node.attr}")
    assert named == []
