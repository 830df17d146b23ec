"""The running simulation of one scene: MuJoCo data, welds, stepping, and its balls.

The scene's physics mode (``Scene.mode``, :mod:`quarc.sim.modes`) sets the control rate and
keeps the balls (:attr:`Sim.balls`): in ``full`` mode free bodies that physics moves, in
``fast`` mode mocap bodies of the scene's drawn model, each anchored to a bowl, to the spoon's
tray or to the world and following its anchor after every control tick. The arm, the spoon, the
bowls, the door and the lift are simulated in both modes.
"""

from __future__ import annotations

import math

import numpy as np

from quarc.sim._mj import mujoco as _mujoco
from quarc.sim.scene import Scene
from quarc.sim.frames import SPOON_IN_HAND
from quarc.sim.handles import as_slice

mujoco = _mujoco()

WORLD_ANCHOR = -1
SPOON_ANCHOR = -2


def unique_pairs(pairs: np.ndarray, n: int) -> np.ndarray:
    """The distinct rows of ``pairs`` ((k, 2) integers in ``[0, n)``) in ascending
    lexicographic order: ``np.unique(pairs, axis=0)``, without its sort of structured rows
    (20 times slower on a tick's contacts)."""
    key = pairs[:, 0].astype(np.int64) * n + pairs[:, 1]
    return pairs[np.unique(key, return_index=True)[1]]


def _quat_mul(a, b) -> np.ndarray:
    out = np.zeros(4)
    mujoco.mju_mulQuat(out, np.asarray(a, float), np.asarray(b, float))
    return out


def _quat_inv(a) -> np.ndarray:
    out = np.zeros(4)
    mujoco.mju_negQuat(out, np.asarray(a, float))
    return out


def _quat_vec(q, v) -> np.ndarray:
    out = np.zeros(3)
    mujoco.mju_rotVecQuat(out, np.asarray(v, float), np.asarray(q, float))
    return out


class Sim:
    def __init__(self, scene: Scene, home_q: np.ndarray):
        self.scene = scene
        self.m = scene.model
        self.d = mujoco.MjData(self.m)
        #: fast mode: the drawn balls' model and data (their positions are ``drawn_data.mocap_pos``)
        self.drawn = scene.drawn
        self.drawn_data = mujoco.MjData(scene.drawn) if scene.drawn is not None else None
        self.h = scene.handles
        self.cfg = scene.cfg
        self.mode = scene.mode
        self.n_balls = len(scene.balls.topping)
        self.sim_time = 0.0  # simulated seconds since construction (not reset)
        self.frame_hook = None  # called as hook(sim) every control tick (video)
        self._home_q = np.asarray(home_q, float)
        self.control_dt = self.mode.control_dt
        self.substeps = max(1, round(self.control_dt / self.m.opt.timestep))  # physics steps per control tick
        #: keep the contacts of every physics step of a tick (for :meth:`contacts`): set while a
        #: strike is armed (:class:`quarc.robot.collisions.Collisions`)
        self.watch = False
        self._seen: list[np.ndarray] = []  # contacts of the last tick's physics steps, while watched
        self._ramp: dict[int, np.ndarray] = {}  # the fractions of a tick's physics steps, by their number
        #: the balls as the mode keeps them (:class:`quarc.sim.modes.Balls`)
        self.balls = self.mode.balls(self)
        self._setup_initial()
        self._initial = self._snapshot()

    # -- setup, reset -------------------------------------------------------------------------
    def _setup_initial(self) -> None:
        m, d, h = self.m, self.d, self.h
        mujoco.mj_resetData(m, d)
        d.qpos[h.arm_qadr] = self._home_q
        d.ctrl[h.arm_act] = self._home_q
        d.qpos[h.finger_qadr] = 0.04
        d.ctrl[h.finger_act] = 0.04
        mujoco.mj_kinematics(m, d)
        # the spoon in the holder (its body starts at the stored pose)
        self.weld_to_world(h.weld_spoon_holder, h.spoon_body)
        self.balls.setup()
        mujoco.mj_forward(m, d)

    def _snapshot(self):
        d, m = self.d, self.m
        return (d.qpos.copy(), d.qvel.copy(), d.act.copy(), d.ctrl.copy(), d.mocap_pos.copy(), d.mocap_quat.copy(),
                d.eq_active.copy(), m.eq_data.copy(), self.balls.snapshot())

    def reset(self) -> None:
        m, d = self.m, self.d
        qpos, qvel, act, ctrl, mpos, mquat, eqa, eqd, balls = self._initial
        mujoco.mj_resetData(m, d)
        d.qpos[:] = qpos
        d.qvel[:] = qvel
        d.act[:] = act
        d.ctrl[:] = ctrl
        d.mocap_pos[:] = mpos
        d.mocap_quat[:] = mquat
        d.eq_active[:] = eqa
        m.eq_data[:] = eqd
        self._seen.clear()
        self.balls.restore(balls)
        mujoco.mj_forward(m, d)

    # -- frames ---------------------------------------------------------------------------------
    def body_pose(self, body: int) -> tuple[np.ndarray, np.ndarray]:
        return self.d.xpos[body].copy(), self.d.xquat[body].copy()

    def to_local(self, body: int, p) -> np.ndarray:
        R = self.d.xmat[body].reshape(3, 3)
        return R.T @ (np.asarray(p, float) - self.d.xpos[body])

    def tray_frame(self) -> tuple[np.ndarray, np.ndarray]:
        s = self.h.spoon_tray_site
        return self.d.site_xpos[s].copy(), self.d.site_xmat[s].reshape(3, 3).copy()

    def hand_pose(self) -> tuple[np.ndarray, np.ndarray]:
        s = self.h.ee_site
        q = np.zeros(4)
        mujoco.mju_mat2Quat(q, self.d.site_xmat[s])
        return self.d.site_xpos[s].copy(), q

    def arm_q(self) -> np.ndarray:
        return self.d.qpos[self.h.arm_qadr].copy()

    # -- welds ----------------------------------------------------------------------------------
    def _set_weld(self, eq: int, relpos, relquat) -> None:
        data = self.m.eq_data[eq]
        data[0:3] = 0.0
        data[3:6] = relpos
        data[6:10] = relquat
        data[10] = 1.0
        self.d.eq_active[eq] = 1

    def weld_current(self, eq: int, body1: int, body2: int) -> None:
        """Activate weld ``eq`` holding ``body2`` where it is relative to ``body1``."""
        p1, q1 = self.body_pose(body1)
        p2, q2 = self.body_pose(body2)
        qi = _quat_inv(q1)
        self._set_weld(eq, _quat_vec(qi, p2 - p1), _quat_mul(qi, q2))

    def weld_to_world(self, eq: int, body: int, pos=None, quat=None) -> None:
        p, q = self.body_pose(body)
        self._set_weld(eq, p if pos is None else pos, q if quat is None else quat)
        self.wake(body)

    def wake(self, body: int) -> None:
        """Wake the sleeping island of ``body`` (writing -0.0 to a velocity wakes it and
        changes nothing else)."""
        m = self.m
        n = m.body_dofnum[body]
        if n:
            a = m.body_dofadr[body]
            if self.d.qvel[a] == 0.0:
                self.d.qvel[a] = -0.0

    def wake_balls(self, idx) -> None:
        """Keep the balls ``idx`` awake (those in a carried bowl), where the mode simulates them."""
        self.balls.wake(idx)

    def wake_balls_near(self, p, radius: float) -> None:
        """Keep the balls within ``radius`` of the point ``p`` awake (those on the spoon's tray),
        where the mode simulates them."""
        self.balls.wake_near(p, radius)

    def release(self, eq: int) -> None:
        self.d.eq_active[eq] = 0

    def welded(self, eq: int) -> bool:
        return bool(self.d.eq_active[eq])

    def spoon_in_hand_relpose(self) -> tuple[np.ndarray, np.ndarray]:
        """The designed grip: the spoon frame ``grip_depth`` below the site, turned half a turn."""
        m, h = self.m, self.h
        sp, sq = m.site_pos[h.ee_site], m.site_quat[h.ee_site]
        return sp + _quat_vec(sq, [0.0, 0.0, self.cfg.grip_depth]), _quat_mul(sq, SPOON_IN_HAND)

    def attach_spoon(self) -> None:
        h = self.h
        pos, quat = self.spoon_in_hand_relpose()
        self._set_weld(h.weld_spoon_hand, pos, quat)
        self.release(h.weld_spoon_holder)

    def stow_spoon(self, pos, quat) -> None:
        h = self.h
        self._set_weld(h.weld_spoon_holder, pos, quat)
        self.release(h.weld_spoon_hand)

    # -- stepping -------------------------------------------------------------------------------
    def step(self, n: int | None = None, ramp=None) -> None:
        """One control tick: ``n`` physics steps (default: the mode's ``substeps``).

        ``ramp``: ``(actuators, start, end)``, the actuators' controls moved linearly from
        ``start`` to ``end`` over the tick's physics steps, as a servo fed at the physics rate
        would see them. While :attr:`watch` is set, the contacts of every physics step of the
        tick are kept for :meth:`contacts`, so that a tick of several steps misses none. The
        balls' ``per_step`` runs after every physics step (``full``: every ball's speed is
        capped), their ``after_tick`` after the tick (``fast``: they follow their anchors)."""
        n = self.substeps if n is None else n
        m, d = self.m, self.d
        seen = self._seen
        seen.clear()
        watch = self.watch
        per_step = self.balls.per_step
        ctrl = d.ctrl
        if ramp is not None:
            act, a, b = ramp
            act = as_slice(act)
            a = np.asarray(a, dtype=float)
            fr = self._ramp.get(n)
            if fr is None:
                fr = self._ramp[n] = (np.arange(1, n + 1) / n)[:, None]
            targets = a + fr * (np.asarray(b, dtype=float) - a)  # np.outer's products, without its overhead
        step = mujoco.mj_step
        if ramp is None and per_step is None and not watch:
            step(m, d, n)  # the same n physics steps, in one call
        else:
            for j in range(n):
                if ramp is not None:
                    ctrl[act] = targets[j]
                step(m, d)
                if per_step is not None:
                    per_step()
                if watch and d.ncon:
                    seen.append(np.array(d.contact.geom[:d.ncon], dtype=np.int32))
        self.sim_time += n * m.opt.timestep
        after = self.balls.after_tick
        if after is not None:
            after()

    def settle(self, seconds: float) -> None:
        for _ in range(max(1, round(seconds / self.control_dt))):
            self.step()
            if self.frame_hook:
                self.frame_hook(self)

    def forward(self) -> None:
        mujoco.mj_forward(self.m, self.d)

    # -- balls ------------------------------------------------------------------------------------
    def ball_positions(self) -> np.ndarray:
        if not self.n_balls:
            return np.zeros((0, 3))
        return self.balls.positions()

    def place_ball(self, i: int, world_pos, anchor: int, vel=None) -> None:
        """Move ball ``i`` to ``world_pos``: anchored to ``anchor`` (``fast`` mode) or teleported
        (``full`` mode)."""
        self.balls.place(i, np.asarray(world_pos, float), anchor, vel)

    # -- contacts ---------------------------------------------------------------------------------
    def contacts(self) -> np.ndarray:
        """(k, 2) geom ids of the contacts of the last tick's physics steps, each pair once (in
        ascending order when there were several steps), while :attr:`watch` is set; otherwise
        none."""
        seen = self._seen
        if not seen:
            return np.zeros((0, 2), dtype=np.int32)
        if len(seen) == 1:
            return seen[0]
        return unique_pairs(np.concatenate(seen), self.m.ngeom)

    # -- bowls ------------------------------------------------------------------------------------
    def bowl_tilt(self, k: int) -> float:
        """Angle in radians between the bowl's axis and the vertical."""
        R = self.d.xmat[self.h.bowls[k].body].reshape(3, 3)
        return math.acos(max(-1.0, min(1.0, R[2, 2])))

    def door_angle(self) -> float:
        return float(self.d.qpos[self.h.door_qadr])

    def lift_height(self) -> float:
        return float(self.d.qpos[self.h.lift_qadr])
