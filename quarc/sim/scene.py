"""A task's scene, assembled from the pieces of :mod:`quarc.sim.pieces` and compiled once.

:func:`build_scene` is the only place that knows the whole layout: table, arm, holder and
spoon, one bowl per container of the task (coloured by its ``colorcode``, tofu bowls with
tofu pudding), the balls of every topping (``ball_count(amount)`` balls in a centred pile,
coloured by the topping's ``colorcode``; where and as what, its physics mode says:
:mod:`quarc.sim.modes`), the dumbwaiter, the camera, and the welds the skills switch on and off.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

from quarc.sim._mj import MJ_LOCK
from quarc.sim._mj import mujoco as _mujoco
from quarc.sim.config import DEFAULT_CONFIG, SceneConfig, ball_count
from quarc.sim.handles import Handles, resolve
from quarc.sim.piles import pile
from quarc.sim import pieces as P
from quarc.sim.holder import stored_spoon_pose
from quarc.tasks.model import Bowl, Task

mujoco = _mujoco()

if TYPE_CHECKING:
    from quarc.sim.modes import PhysicsMode


@dataclass(frozen=True)
class BallInfo:
    """Static facts about each ball, by index: its topping and the bowl it started in."""

    topping: tuple[str, ...]
    origin: tuple[str, ...]


@dataclass
class Scene:
    model: "mujoco.MjModel"
    handles: Handles
    balls: BallInfo
    bowls: tuple[Bowl, ...]
    mode: "PhysicsMode"  # quarc.sim.modes
    cfg: SceneConfig
    #: ``fast`` mode: the balls, drawn but not simulated (see :func:`quarc.sim.pieces.new_drawn_spec`)
    drawn: "mujoco.MjModel | None" = None


def scene_spec(bowls, mode: "PhysicsMode", cfg: SceneConfig = DEFAULT_CONFIG, robot: bool = True,
               dumbwaiter: bool = True, holder: bool = True, balls_spec=None):
    """The :class:`mujoco.MjSpec` of a scene with ``bowls`` (task :class:`Bowl` objects) in the
    physics ``mode`` (:class:`quarc.sim.modes.PhysicsMode`).

    Returns ``(spec, ball_topping, ball_origin)``. The balls go into ``balls_spec`` when given
    (``fast`` mode's drawn model), else into ``spec``. The optional parts make tiny scenes for
    tests (a table and one bowl; the robot alone)."""
    spec = P.new_spec(cfg, mode)
    P.add_table(spec, cfg)
    if robot:
        P.add_robot(spec, cfg)
    pos, quat = stored_spoon_pose(cfg)
    if holder:
        P.add_holder_and_spoon(spec, cfg, pos, quat)
    topping: list[str] = []
    origin: list[str] = []
    n = 0
    for b in bowls:
        P.add_bowl(spec, cfg, b.color, b.x, b.y, b.colorcode, tofu=b.tofu)
        if b.tofu:
            continue
        counts = [(t, ball_count(t.amount)) for t in b.toppings if t.amount > 0]
        slots = pile(cfg.bowl, cfg.ball_radius, sum(c for _, c in counts))
        k = 0
        for t, c in counts:
            world = [(b.x + sx, b.y + sy, cfg.table_top + sz) for sx, sy, sz in slots[k:k + c]]
            n = mode.add_balls(spec if balls_spec is None else balls_spec, cfg, n, world, t.colorcode)
            topping += [t.name] * c
            origin += [b.color] * c
            k += c
    if dumbwaiter:
        P.add_dumbwaiter(spec, cfg)
    P.add_tofu_piece(spec, cfg)
    P.add_camera(spec, cfg)
    if robot and holder:
        hand = P.ROBOT_PREFIX + "panda0_link7"
        P.add_weld(spec, "spoon_in_hand", hand, "spoon")
        P.add_weld(spec, "spoon_in_holder", "spoon")
        for b in bowls:
            P.add_weld(spec, f"bowl_{b.color}_in_hand", hand, f"bowl_{b.color}")
            P.add_weld(spec, f"bowl_{b.color}_fixed", f"bowl_{b.color}")
        if dumbwaiter:
            P.add_weld(spec, "door_in_hand", hand, "door")
    return spec, tuple(topping), tuple(origin)


def build_scene(task: Task, mode: "PhysicsMode", cfg: SceneConfig = DEFAULT_CONFIG) -> Scene:
    """Compile the scene of ``task`` for the physics ``mode`` (:func:`quarc.sim.modes.physics_mode`)."""
    drawn_spec = mode.drawn_spec()
    spec, topping, origin = scene_spec(task.bowls, mode, cfg, balls_spec=drawn_spec)
    with MJ_LOCK:
        model = spec.compile()
        drawn = drawn_spec.compile() if drawn_spec is not None else None
    handles = resolve(model, tuple((b.color, b.tofu) for b in task.bowls), len(topping), mode, drawn)
    return Scene(model, handles, BallInfo(topping, origin), task.bowls, mode, cfg, drawn)
