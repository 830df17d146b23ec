"""Names resolved once: after a scene is compiled, every id and address the simulation uses is
looked up here and kept in a frozen :class:`Handles`. Nothing else calls ``mj_name2id``.
A failed lookup lists the names that exist.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from quarc.errors import QuarcError
from quarc.sim._mj import mujoco as _mujoco
from quarc.sim.pieces import ROBOT_PREFIX

mujoco = _mujoco()


def as_slice(idx):
    """``idx`` (ascending integers) as a slice when they are consecutive, else as they are: the
    same elements, and a slice is cheaper to read and assign than an index array."""
    if isinstance(idx, slice) or len(idx) == 0:
        return idx
    a, b = int(idx[0]), int(idx[-1])
    return slice(a, b + 1) if b - a + 1 == len(idx) and bool(np.all(np.diff(idx) == 1)) else idx


ARM_JOINTS = tuple(f"{ROBOT_PREFIX}robot:panda0_joint{i}" for i in range(1, 8))
ARM_ACTUATORS = tuple(f"{ROBOT_PREFIX}panda0_joint{i}" for i in range(1, 8))
FINGER_JOINTS = (f"{ROBOT_PREFIX}robot:panda0_finger_joint1", f"{ROBOT_PREFIX}robot:panda0_finger_joint2")
FINGER_ACTUATORS = (f"{ROBOT_PREFIX}r_gripper_finger_joint", f"{ROBOT_PREFIX}l_gripper_finger_joint")
HAND_BODY = f"{ROBOT_PREFIX}panda0_link7"
EE_SITE = f"{ROBOT_PREFIX}end_effector"


class NameNotFound(QuarcError):
    pass


def _id(model, obj, name: str) -> int:
    i = mujoco.mj_name2id(model, obj, name)
    if i < 0:
        n = {mujoco.mjtObj.mjOBJ_BODY: model.nbody, mujoco.mjtObj.mjOBJ_JOINT: model.njnt,
             mujoco.mjtObj.mjOBJ_GEOM: model.ngeom, mujoco.mjtObj.mjOBJ_SITE: model.nsite,
             mujoco.mjtObj.mjOBJ_ACTUATOR: model.nu, mujoco.mjtObj.mjOBJ_EQUALITY: model.neq,
             mujoco.mjtObj.mjOBJ_CAMERA: model.ncam}.get(obj, 0)
        names = [mujoco.mj_id2name(model, obj, k) for k in range(n)]
        names = [x for x in names if x and not x.startswith("ball_")][:60]
        raise NameNotFound(f"no {obj.name[6:].lower()} named {name!r} in the scene; there are: {', '.join(names)}")
    return i


@dataclass(frozen=True)
class BowlHandle:
    color: str
    body: int
    qadr: int  # free joint: 3 position + 4 quaternion
    dadr: int
    weld: int  # bowl_<color>_in_hand
    fixed: int  # bowl_<color>_fixed: holds a knocked-over bowl where it fell
    geoms: tuple[int, ...]
    tofu: bool


@dataclass(frozen=True)
class Handles:
    # arm
    arm_qadr: np.ndarray
    arm_dadr: np.ndarray
    arm_act: np.ndarray
    finger_qadr: np.ndarray
    finger_act: np.ndarray
    hand_body: int
    ee_site: int
    # spoon
    spoon_body: int
    spoon_qadr: int
    spoon_dadr: int
    spoon_tray_site: int
    spoon_geoms: tuple[int, ...]
    weld_spoon_hand: int
    weld_spoon_holder: int
    # bowls and balls
    bowls: tuple[BowlHandle, ...]
    ball_body: np.ndarray  # full mode, else empty
    ball_mocap: np.ndarray  # fast mode: mocap ids in the scene's drawn model, else empty
    ball_qadr: np.ndarray  # full mode, else empty
    ball_dadr: np.ndarray
    ball_geom: np.ndarray  # full mode, else empty
    # dumbwaiter
    door_body: int
    door_qadr: int
    door_dadr: int
    door_geoms: tuple[int, ...]
    weld_door_hand: int
    lift_body: int
    lift_qadr: int
    lift_act: int
    camera: int
    tofu_mocap: int
    # geom -> owner: -1 none, 0.. bowls index, BALL_OWNER, SPOON_OWNER, DOOR_OWNER
    geom_owner: np.ndarray

    def bowl(self, color: str) -> BowlHandle:
        for b in self.bowls:
            if b.color == color:
                return b
        raise NameNotFound(f"no {color} bowl in the scene; there are: {', '.join(b.color for b in self.bowls)}")


SPOON_OWNER, DOOR_OWNER, BALL_OWNER = 100, 101, 102


#: The balls' (body, mocap, qpos address, dof address, geom) ids; what a mode does not use is empty.
BallHandles = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]
_NONE = np.zeros(0, dtype=np.int32)


def free_ball_handles(model, n_balls: int, owner: np.ndarray) -> BallHandles:
    """The balls as free bodies of ``model`` (``full`` mode); their geoms marked in ``owner``."""
    O = mujoco.mjtObj
    ball_body = np.array([_id(model, O.mjOBJ_BODY, f"ball_{i}") for i in range(n_balls)], dtype=np.int32)
    ball_geom = np.array([_id(model, O.mjOBJ_GEOM, f"ball_{i}") for i in range(n_balls)], dtype=np.int32)
    if n_balls:
        owner[ball_geom] = BALL_OWNER
    bj = [_id(model, O.mjOBJ_JOINT, f"ball_{i}_free") for i in range(n_balls)]
    ball_qadr = np.array([model.jnt_qposadr[j] for j in bj], dtype=np.int32)
    ball_dadr = np.array([model.jnt_dofadr[j] for j in bj], dtype=np.int32)
    return ball_body, _NONE, ball_qadr, ball_dadr, ball_geom


def drawn_ball_handles(model, n_balls: int) -> BallHandles:
    """The balls as mocap bodies of ``model``, the drawn model of ``fast`` mode."""
    ball_mocap = np.array([model.body_mocapid[_id(model, mujoco.mjtObj.mjOBJ_BODY, f"ball_{i}")] for i in range(n_balls)],
                          dtype=np.int32)
    return _NONE, ball_mocap, _NONE, _NONE, _NONE


def resolve(model, bowls: tuple[tuple[str, bool], ...], n_balls: int, mode, drawn=None) -> Handles:
    """Look every name up once. ``bowls``: (colour, tofu) in scene order; ``mode``: the physics
    mode (:mod:`quarc.sim.modes`), which finds the balls; ``drawn``: the model holding ``fast``
    mode's balls (default: ``model``)."""
    O = mujoco.mjtObj
    jid = lambda n: _id(model, O.mjOBJ_JOINT, n)  # noqa: E731
    arm_j = [jid(n) for n in ARM_JOINTS]
    fin_j = [jid(n) for n in FINGER_JOINTS]
    owner = np.full(model.ngeom, -1, dtype=np.int32)

    def body_geoms(body: int) -> tuple[int, ...]:
        return tuple(int(g) for g in range(model.ngeom) if model.geom_bodyid[g] == body)

    bh = []
    for k, (color, tofu) in enumerate(bowls):
        body = _id(model, O.mjOBJ_BODY, f"bowl_{color}")
        j = jid(f"bowl_{color}_free")
        geoms = body_geoms(body)
        owner[list(geoms)] = k
        bh.append(BowlHandle(color, body, int(model.jnt_qposadr[j]), int(model.jnt_dofadr[j]),
                             _id(model, O.mjOBJ_EQUALITY, f"bowl_{color}_in_hand"),
                             _id(model, O.mjOBJ_EQUALITY, f"bowl_{color}_fixed"), geoms, tofu))
    spoon = _id(model, O.mjOBJ_BODY, "spoon")
    sj = jid("spoon_free")
    spoon_geoms = body_geoms(spoon)
    owner[list(spoon_geoms)] = SPOON_OWNER
    door = _id(model, O.mjOBJ_BODY, "door")
    dj = jid("door_hinge")
    door_geoms = body_geoms(door)
    owner[list(door_geoms)] = DOOR_OWNER
    lift = _id(model, O.mjOBJ_BODY, "lift")
    lj = jid("lift_slide")
    ball_body, ball_mocap, ball_qadr, ball_dadr, ball_geom = mode.ball_handles(model, drawn, n_balls, owner)
    return Handles(
        arm_qadr=np.array([model.jnt_qposadr[j] for j in arm_j], dtype=np.int32),
        arm_dadr=np.array([model.jnt_dofadr[j] for j in arm_j], dtype=np.int32),
        arm_act=np.array([_id(model, O.mjOBJ_ACTUATOR, n) for n in ARM_ACTUATORS], dtype=np.int32),
        finger_qadr=np.array([model.jnt_qposadr[j] for j in fin_j], dtype=np.int32),
        finger_act=np.array([_id(model, O.mjOBJ_ACTUATOR, n) for n in FINGER_ACTUATORS], dtype=np.int32),
        hand_body=_id(model, O.mjOBJ_BODY, HAND_BODY),
        ee_site=_id(model, O.mjOBJ_SITE, EE_SITE),
        spoon_body=spoon, spoon_qadr=int(model.jnt_qposadr[sj]), spoon_dadr=int(model.jnt_dofadr[sj]),
        spoon_tray_site=_id(model, O.mjOBJ_SITE, "spoon_tray"), spoon_geoms=spoon_geoms,
        weld_spoon_hand=_id(model, O.mjOBJ_EQUALITY, "spoon_in_hand"),
        weld_spoon_holder=_id(model, O.mjOBJ_EQUALITY, "spoon_in_holder"),
        bowls=tuple(bh), ball_body=ball_body, ball_mocap=ball_mocap, ball_qadr=ball_qadr, ball_dadr=ball_dadr,
        ball_geom=ball_geom,
        door_body=door, door_qadr=int(model.jnt_qposadr[dj]), door_dadr=int(model.jnt_dofadr[dj]),
        door_geoms=door_geoms, weld_door_hand=_id(model, O.mjOBJ_EQUALITY, "door_in_hand"),
        lift_body=lift, lift_qadr=int(model.jnt_qposadr[lj]), lift_act=_id(model, O.mjOBJ_ACTUATOR, "lift"),
        camera=_id(model, O.mjOBJ_CAMERA, "paper"),
        tofu_mocap=int(model.body_mocapid[_id(model, O.mjOBJ_BODY, "tofu_piece")]),
        geom_owner=owner,
    )
