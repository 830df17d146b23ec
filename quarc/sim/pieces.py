"""Scene builders, one per object, each adding named bodies, geoms, sites and joints to an
:class:`mujoco.MjSpec`. :func:`quarc.sim.scene.build_scene` puts them together for a task.

Names are the contract with :mod:`quarc.sim.handles`: ``table``, ``spoon`` (site
``spoon_tray``), ``holder``, ``bowl_<color>``, ``ball_<i>``, ``door`` (joint ``door_hinge``),
``lift`` (joint ``lift_slide``), camera ``paper``, welds ``spoon_in_hand``, ``spoon_in_holder``,
``bowl_<color>_in_hand``, ``door_in_hand``. The arm keeps the Panda assets' names behind the
prefix ``panda/``.

Contacts are filtered by bit masks so that only what matters is computed: bowls touch the
table, the lift, each other, the balls, the spoon and the door; balls touch everything but the
door and the arm; the arm collides with nothing (its paths keep it clear; everything it moves is
held by a weld).

In ``fast`` mode the balls are not part of the simulated model at all: the skills move them,
and physics would only pay for them at every step. They are mocap bodies of a second model
(:func:`new_drawn_spec`) that is never stepped; the renderer draws its geoms into the scene.
Which builder a scene uses, and the simulator's options, its physics mode says
(:mod:`quarc.sim.modes`).
"""

from __future__ import annotations

import functools
import math
import warnings

import numpy as np

from quarc.sim._mj import mujoco as _mujoco
from quarc.sim.assets import panda_xml
from quarc.sim.colors import rgba
from quarc.sim.config import SceneConfig
from quarc.sim.holder import HOLDER_FLOOR

mujoco = _mujoco()

ROBOT_PREFIX = "panda/"

# contact classes (contype bit) and what each class collides with (conaffinity)
WORLD, BOWL, BALL, SPOON, DOOR, LIFT, WALL = 1, 4, 8, 16, 32, 64, 128
AFFINITY = {
    WORLD: BOWL | BALL,
    BOWL: WORLD | BOWL | WALL | BALL | SPOON | DOOR | LIFT,
    WALL: BOWL | WALL | BALL | SPOON | DOOR,
    BALL: WORLD | BOWL | WALL | BALL | SPOON | LIFT,
    SPOON: BOWL | WALL | BALL,
    DOOR: BOWL | WALL,
    LIFT: BOWL | BALL,
}

WOOD = (0.72, 0.56, 0.40, 1.0)
LIGHT_WOOD = (0.83, 0.70, 0.52, 1.0)
STEEL = (0.75, 0.77, 0.80, 1.0)
CABINET = (0.86, 0.86, 0.83, 1.0)
DOOR_RGBA = (0.70, 0.74, 0.78, 1.0)
TOFU_RGBA = (0.97, 0.90, 0.68, 1.0)

G = mujoco.mjtGeom


def _mat2quat(R) -> list[float]:
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.asarray(R, dtype=float).reshape(9))
    return q.tolist()


def _collide(geom, cls: int, on: bool = True) -> None:
    geom.contype = cls if on else 0
    geom.conaffinity = AFFINITY[cls] if on else 0


def _visual(geom) -> None:
    geom.contype = 0
    geom.conaffinity = 0
    geom.mass = 0.0
    geom.density = 0.0


def new_spec(cfg: SceneConfig, mode) -> "mujoco.MjSpec":
    """An empty scene with the simulator options of the physics ``mode``
    (:class:`quarc.sim.modes.PhysicsMode`: its step and solver)."""
    spec = mujoco.MjSpec()
    spec.modelname = "quarc"
    spec.compiler.degree = False
    spec.nuser_actuator = 5  # what the Panda assets declare
    o = spec.option
    o.timestep = mode.timestep
    o.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    mode.configure(o)
    o.enableflags |= mujoco.mjtEnableBit.mjENBL_SLEEP
    o.sleep_tolerance = 5e-3
    v = spec.visual
    v.global_.offwidth = max(cfg.width, 1920)
    v.global_.offheight = max(cfg.height, 1080)
    v.quality.shadowsize = 0
    v.quality.offsamples = 0
    v.quality.numslices = 16
    v.quality.numstacks = 8
    v.headlight.ambient = [0.35, 0.35, 0.35]
    v.headlight.diffuse = [0.45, 0.45, 0.45]
    v.headlight.specular = [0.05, 0.05, 0.05]
    return spec


def new_drawn_spec() -> "mujoco.MjSpec":
    """An empty model for what ``fast`` mode draws but does not simulate (its balls): never
    stepped, only its kinematics are computed before a frame is rendered
    (:class:`quarc.sim.render.Renderer` adds its geoms to the scene's)."""
    spec = mujoco.MjSpec()
    spec.modelname = "quarc_drawn"
    spec.compiler.degree = False
    return spec


# --- furniture ---------------------------------------------------------------------------
def add_table(spec, cfg: SceneConfig) -> None:
    """Floor, table top (the only part bowls stand on), legs, lights."""
    wb = spec.worldbody
    floor = wb.add_geom(name="floor", type=G.mjGEOM_PLANE, size=[3, 3, 0.1], rgba=[0.55, 0.55, 0.57, 1])
    _collide(floor, WORLD)
    (x0, x1), (y0, y1) = cfg.table_x, cfg.table_y
    t = cfg.table_thickness
    table = wb.add_body(name="table", pos=[(x0 + x1) / 2, (y0 + y1) / 2, cfg.table_top - t / 2])
    top = table.add_geom(name="table_top", type=G.mjGEOM_BOX, size=[(x1 - x0) / 2, (y1 - y0) / 2, t / 2],
                         rgba=list(LIGHT_WOOD), friction=[0.8, 0.005, 0.0001])
    _collide(top, WORLD)
    h = cfg.table_top - t
    for sx in (-1, 1):
        for sy in (-1, 1):
            leg = table.add_geom(type=G.mjGEOM_BOX, size=[0.025, 0.025, h / 2], rgba=list(WOOD),
                                 pos=[sx * ((x1 - x0) / 2 - 0.04), sy * ((y1 - y0) / 2 - 0.04), -t / 2 - h / 2])
            _visual(leg)
    wb.add_light(name="sun", pos=[0.6, 0.0, 2.5], dir=[-0.2, 0.05, -1.0], type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL,
                 diffuse=[0.55, 0.55, 0.55], specular=[0.1, 0.1, 0.1], castshadow=False)


def add_robot(spec, cfg: SceneConfig) -> None:
    """The Franka Panda of gymnasium-robotics on a pedestal, link0 at (0, 0, mount_z).

    Gravity is compensated on the arm's bodies (a real Panda's controller does the same) and
    its geoms collide with nothing: the skills' paths keep the arm clear of the furniture,
    and what it moves (spoon, bowl, door) is held by a weld."""
    child = mujoco.MjSpec.from_string(panda_xml())
    child.option.timestep = spec.option.timestep  # the assets' own 2 ms would conflict with ``fast`` mode's
    for b in child.bodies:
        b.gravcomp = 1.0
    for g in child.geoms:
        g.contype = 0
        g.conaffinity = 0
    frame = spec.worldbody.add_frame(pos=[0.0, 0.0, cfg.mount_z])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        spec.attach(child, frame=frame, prefix=ROBOT_PREFIX)
    ped = spec.worldbody.add_geom(name="pedestal", type=G.mjGEOM_BOX, size=[0.11, 0.11, cfg.mount_z / 2],
                                  pos=[-0.02, 0.0, cfg.mount_z / 2], rgba=[0.3, 0.3, 0.32, 1])
    _visual(ped)


def add_holder_and_spoon(spec, cfg: SceneConfig, stored_pos, stored_quat) -> None:
    """The tool holder (a pocket open towards +y) and the spoon, stored in it.

    ``stored_pos``/``stored_quat``: the spoon frame's pose in the holder (see
    :mod:`quarc.sim.holder`). The spoon is a free body kept by one of two welds,
    ``spoon_in_holder`` (active at the start) or ``spoon_in_hand``."""
    hx, hy = cfg.holder_xy
    sx, sy, sz = cfg.holder_size
    zt = cfg.table_top
    holder = spec.worldbody.add_body(name="holder", pos=[hx, hy, zt])
    w = 0.006
    parts = [
        ("holder_floor", [sx / 2, sy / 2, HOLDER_FLOOR / 2], [0, 0, HOLDER_FLOOR / 2]),
        ("holder_back", [sx / 2, w / 2, sz / 2], [0, -sy / 2 + w / 2, sz / 2]),
        ("holder_left", [w / 2, sy / 2, sz / 2], [-sx / 2 + w / 2, 0, sz / 2]),
        ("holder_right", [w / 2, sy / 2, sz / 2], [sx / 2 - w / 2, 0, sz / 2]),
        ("holder_board", [sx / 2 + 0.01, w / 2, 0.06], [0, -sy / 2 - w / 2, 0.06]),
    ]
    for name, size, pos in parts:
        g = holder.add_geom(name=name, type=G.mjGEOM_BOX, size=size, pos=pos, rgba=list(WOOD))
        _collide(g, WORLD)

    sp = cfg.spoon
    spoon = spec.worldbody.add_body(name="spoon", pos=list(stored_pos), quat=list(stored_quat))
    spoon.gravcomp = 1.0
    spoon.add_freejoint(name="spoon_free")
    t, L, W, hw = sp.thickness, sp.tray_length, sp.tray_width, sp.tray_wall
    back = sp.tray_x - L / 2
    geoms = [
        ("spoon_grip", G.mjGEOM_BOX, [sp.grip_length / 2 + 0.005, 0.007, 0.004], [-sp.grip_length / 2 + 0.005, 0, 0], None),
        ("spoon_floor", G.mjGEOM_BOX, [L / 2, W / 2, t / 2], [sp.tray_x, 0, -sp.tray_z - t / 2], None),
        ("spoon_back", G.mjGEOM_BOX, [t / 2, W / 2, hw / 2], [back + t / 2, 0, -sp.tray_z + hw / 2], None),
        ("spoon_side_l", G.mjGEOM_BOX, [L / 2, t / 2, hw / 2], [sp.tray_x, W / 2 - t / 2, -sp.tray_z + hw / 2], None),
        ("spoon_side_r", G.mjGEOM_BOX, [L / 2, t / 2, hw / 2], [sp.tray_x, -W / 2 + t / 2, -sp.tray_z + hw / 2], None),
    ]
    for name, typ, size, pos, _ in geoms:
        g = spoon.add_geom(name=name, type=typ, size=size, pos=pos, rgba=list(STEEL), mass=sp.mass / 6,
                           friction=[0.5, 0.005, 0.0001])
        _collide(g, SPOON)
    neck = spoon.add_geom(name="spoon_neck", type=G.mjGEOM_CAPSULE, size=[0.004, 0, 0],
                          fromto=[0.0, 0, 0, back + 0.002, 0, -sp.tray_z + hw], rgba=list(STEEL), mass=sp.mass / 6)
    _collide(neck, SPOON)
    spoon.add_site(name="spoon_tray", pos=[sp.tray_x, 0, -sp.tray_z], size=[0.004, 0, 0], rgba=[1, 0, 0, 0])
    spoon.add_site(name="spoon_grip", pos=[0, 0, 0], size=[0.004, 0, 0], rgba=[0, 1, 0, 0])


# --- bowls and food ----------------------------------------------------------------------
@functools.lru_cache(maxsize=8)
def _wall_segments(bg) -> tuple:
    """The flared wall of a bowl of geometry ``bg`` as ``bg.segments`` boxes: (half sizes,
    position, orientation) of each in the bowl's frame (the same for every bowl of a scene and
    every scene of the geometry: computed once)."""
    z0, z1 = bg.wall_lift, bg.height + bg.wall_lift
    r0 = bg.floor_radius - bg.flare * (bg.base - bg.wall_lift)
    r1 = bg.rim_radius - bg.wall
    alpha = math.atan2(r1 - r0, z1 - z0)
    half_len = math.hypot(r1 - r0, z1 - z0) / 2
    half_tan = math.pi * bg.rim_radius / bg.segments * 1.04
    ca, sa = math.cos(alpha), math.sin(alpha)
    out = []
    for i in range(bg.segments):
        th = 2 * math.pi * i / bg.segments
        er = np.array([math.cos(th), math.sin(th), 0.0])
        ez = np.array([0.0, 0.0, 1.0])
        t = np.cross(ez, er)
        n = ca * er - sa * ez  # outward normal of the wall
        d = sa * er + ca * ez  # up the wall
        mid = er * (r0 + r1) / 2 + ez * (z0 + z1) / 2 + n * bg.wall / 2
        R = np.column_stack([-t, n, d])
        out.append(((half_tan, bg.wall / 2, half_len), tuple(mid.tolist()), tuple(_mat2quat(R))))
    return tuple(out)


def add_bowl(spec, cfg: SceneConfig, name: str, x: float, y: float, color: str, tofu: bool = False) -> None:
    """A flared bowl of ``cfg.bowl`` geometry, coloured ``color`` (a matplotlib/CSS name),
    standing at (x, y) on the table; a tofu bowl holds a disc of tofu pudding."""
    bg = cfg.bowl
    col = rgba(color)
    body = spec.worldbody.add_body(name=f"bowl_{name}", pos=[x, y, cfg.table_top])
    body.add_freejoint(name=f"bowl_{name}_free")
    base = body.add_geom(name=f"bowl_{name}_base", type=G.mjGEOM_CYLINDER, size=[bg.floor_radius + bg.wall, bg.base / 2, 0],
                         pos=[0, 0, bg.base / 2], rgba=col, mass=bg.mass * 0.6, friction=[0.8, 0.005, 0.0001])
    _collide(base, BOWL)
    for i, (size, pos, quat) in enumerate(_wall_segments(bg)):
        g = body.add_geom(name=f"bowl_{name}_wall{i}", type=G.mjGEOM_BOX, size=list(size), pos=list(pos),
                          quat=list(quat), rgba=col, mass=bg.mass * 0.4 / bg.segments, friction=[0.6, 0.005, 0.0001])
        _collide(g, WALL)
    if tofu:
        h = bg.tofu_height
        # soft pudding: what lands on it stays there (high sliding and rolling friction)
        lo = body.add_geom(name=f"bowl_{name}_tofu", type=G.mjGEOM_CYLINDER, size=[bg.inner_radius(bg.base + h / 2) - 0.003, h / 2, 0],
                           pos=[0, 0, bg.base + h / 2], rgba=list(TOFU_RGBA), mass=0.05, condim=6,
                           friction=[1.5, 0.02, 0.01], priority=1)
        _collide(lo, WALL)
        top = body.add_geom(name=f"bowl_{name}_tofu_top", type=G.mjGEOM_CYLINDER,
                            size=[bg.inner_radius(bg.base + h) - 0.002, 0.002, 0], pos=[0, 0, bg.base + h - 0.002],
                            rgba=list(TOFU_RGBA), mass=0.005, condim=6, friction=[1.5, 0.02, 0.01], priority=1,
                            solref=[0.01, 1.0])
        _collide(top, WALL)
    body.add_site(name=f"bowl_{name}_center", pos=[0, 0, bg.base], size=[0.004, 0, 0], rgba=[0, 0, 0, 0])


def add_free_balls(spec, cfg: SceneConfig, start: int, positions, color: str) -> int:
    """Balls of one topping at world ``positions`` [(x, y, z), ...], named ``ball_<i>`` from
    ``start``: free bodies that physics moves (``full`` mode). Returns the next free index."""
    col = rgba(color)
    r = cfg.ball_radius
    for k, p in enumerate(positions):
        i = start + k
        b = spec.worldbody.add_body(name=f"ball_{i}", pos=list(p))
        b.add_freejoint(name=f"ball_{i}_free")
        g = b.add_geom(name=f"ball_{i}", type=G.mjGEOM_SPHERE, size=[r, 0, 0], rgba=col, mass=cfg.ball_mass,
                       condim=6, friction=[0.6, 0.003, 0.0015], solref=[0.004, 1.0])
        _collide(g, BALL)
    return start + len(positions)


def add_drawn_balls(spec, cfg: SceneConfig, start: int, positions, color: str) -> int:
    """The same balls as mocap bodies without contacts, moved by the skills (``fast`` mode, in
    the drawn model of :func:`new_drawn_spec`). Returns the next free index."""
    col = rgba(color)
    r = cfg.ball_radius
    for k, p in enumerate(positions):
        i = start + k
        b = spec.worldbody.add_body(name=f"ball_{i}", pos=list(p))
        b.mocap = True
        g = b.add_geom(name=f"ball_{i}", type=G.mjGEOM_SPHERE, size=[r, 0, 0], rgba=col)
        _visual(g)
    return start + len(positions)


def add_tofu_piece(spec, cfg: SceneConfig) -> None:
    """A spoonful of tofu pudding (a mocap body, hidden below the floor until a tofu bowl is
    scooped)."""
    b = spec.worldbody.add_body(name="tofu_piece", pos=[0, 0, -1])
    b.mocap = True
    g = b.add_geom(name="tofu_piece", type=G.mjGEOM_BOX, size=[0.016, 0.012, 0.008], rgba=list(TOFU_RGBA))
    _visual(g)


# --- the dumbwaiter ----------------------------------------------------------------------
def add_dumbwaiter(spec, cfg: SceneConfig) -> None:
    """A lift shaft beside the table with its opening at table height, a door hinged on the
    opening's +x edge (joint ``door_hinge``, 0 = closed) and a lift platform (joint
    ``lift_slide``, actuator ``lift``); the call button stands on a bracket left of the shaft."""
    wb = spec.worldbody
    (x0, x1), (y0, y1) = cfg.cabinet_x, cfg.cabinet_y
    zt, H = cfg.table_top, cfg.cabinet_height
    top = zt + H
    w = 0.015
    hx, hy = cfg.hinge_xy
    ox0, ox1 = hx - cfg.door_width, hx  # the opening
    cab = wb.add_body(name="cabinet", pos=[0, 0, 0])

    def box(name, lo, hi, rgb=CABINET, collide=True):
        c = [(a + b) / 2 for a, b in zip(lo, hi)]
        s = [(b - a) / 2 for a, b in zip(lo, hi)]
        g = cab.add_geom(name=name, type=G.mjGEOM_BOX, size=s, pos=c, rgba=list(rgb))
        if collide:
            _collide(g, WORLD)
        else:
            _visual(g)
        return g

    box("cab_left", (x0, y0, 0), (x0 + w, y1, top))
    box("cab_right", (x1 - w, y0, 0), (x1, y1, top))
    box("cab_back", (x0, y1 - w, 0), (x1, y1, top))
    box("cab_top", (x0, y0, top - 0.02), (x1, y1, top))
    box("cab_pillar_l", (x0, y0, 0), (ox0, y0 + w, top))
    box("cab_pillar_r", (ox1, y0, 0), (x1, y0 + w, top))
    box("cab_lintel", (x0, y0, zt + cfg.opening_height), (x1, y0 + w, top))
    box("cab_apron", (x0, y0, 0), (x1, y0 + w, zt - 0.02))
    bx, by = cfg.button_xy
    box("button_panel", (bx - 0.03, by - 0.05, zt + cfg.button_height - 0.04), (x0, by + 0.05, zt + cfg.button_height - 0.012))
    btn = cab.add_geom(name="button", type=G.mjGEOM_CYLINDER, size=[0.014, 0.006, 0],
                       pos=[bx, by, zt + cfg.button_height - 0.006], rgba=[0.85, 0.1, 0.1, 1])
    _visual(btn)

    lift = wb.add_body(name="lift", pos=[(ox0 + ox1) / 2, (y0 + w + y1 - w) / 2, zt - 0.01])
    lift.gravcomp = 1.0
    lift.add_joint(name="lift_slide", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0, 0, 1], range=[0, cfg.lift_travel + 0.02],
                   damping=50.0)
    plat = lift.add_geom(name="lift_platform", type=G.mjGEOM_BOX,
                         size=[(ox1 - ox0) / 2 - 0.002, (y1 - y0 - 2 * w) / 2 - 0.002, 0.01], rgba=[0.6, 0.62, 0.66, 1],
                         mass=1.0, friction=[0.9, 0.005, 0.0001])
    _collide(plat, LIFT)
    act = spec.add_actuator(name="lift", target="lift_slide", trntype=mujoco.mjtTrn.mjTRN_JOINT)
    act.set_to_position(kp=3000.0, kv=300.0)
    act.ctrlrange = [0, cfg.lift_travel]
    act.ctrllimited = True

    door = wb.add_body(name="door", pos=[hx, hy, zt])
    door.add_joint(name="door_hinge", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 0, 1],
                   range=[0.0, cfg.door_open_angle + 0.08], damping=2.0, frictionloss=0.3)
    t, dw, dh = cfg.door_thickness, cfg.door_width, cfg.door_height
    leaf = door.add_geom(name="door_leaf", type=G.mjGEOM_BOX, size=[dw / 2 - 0.002, t / 2, dh / 2],
                         pos=[-dw / 2, -t / 2, 0.005 + dh / 2], rgba=list(DOOR_RGBA), mass=1.5)
    _collide(leaf, DOOR)
    hxr = -dw + cfg.handle_offset
    hyr = -t - cfg.handle_standoff
    hz = cfg.handle_height
    bar = door.add_geom(name="door_handle", type=G.mjGEOM_CAPSULE, size=[0.007, 0, 0],
                        fromto=[hxr - 0.035, hyr, hz, hxr + 0.035, hyr, hz], rgba=[0.25, 0.25, 0.28, 1], mass=0.05)
    _collide(bar, DOOR)
    for s in (-1, 1):
        st = door.add_geom(type=G.mjGEOM_CAPSULE, size=[0.005, 0, 0],
                           fromto=[hxr + s * 0.03, -t, hz, hxr + s * 0.03, hyr, hz], rgba=[0.25, 0.25, 0.28, 1], mass=0.01)
        _collide(st, DOOR)
    door.add_site(name="door_handle", pos=[hxr, hyr, hz], size=[0.005, 0, 0], rgba=[0, 0, 0, 0])


# --- welds ---------------------------------------------------------------------------------
def add_weld(spec, name: str, body1: str, body2: str | None = None) -> None:
    """An inactive weld of ``body2`` to ``body1`` (of ``body1`` to the world when ``body2`` is
    None); the simulation sets its relative pose when it activates it."""
    if body2 is None:
        body1, body2 = "world", body1
    e = spec.add_equality(name=name, type=mujoco.mjtEq.mjEQ_WELD, objtype=mujoco.mjtObj.mjOBJ_BODY,
                          name1=body1, name2=body2, active=False)
    e.solref = [0.01, 1.0]


# --- camera ------------------------------------------------------------------------------
def look_at_quat(pos, target) -> list[float]:
    """Orientation of a MuJoCo camera at ``pos`` looking at ``target`` with world +z up."""
    f = np.asarray(target, float) - np.asarray(pos, float)
    f /= np.linalg.norm(f)
    right = np.cross(f, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, f)
    return _mat2quat(np.column_stack([right, up, -f]))


def add_camera(spec, cfg: SceneConfig, name: str = "paper") -> None:
    """The paper's camera: high above the far side of the table, facing the robot."""
    spec.worldbody.add_camera(name=name, pos=list(cfg.camera_pos), quat=look_at_quat(cfg.camera_pos, cfg.camera_target),
                              fovy=cfg.camera_fovy)
