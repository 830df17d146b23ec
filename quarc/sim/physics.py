"""The running simulation of one scene: MuJoCo data, welds, stepping, and the balls of ``fast``
mode.

In ``full`` mode every ball is a free body and physics moves it. In ``fast`` mode balls are not
simulated: they are mocap bodies of the scene's *drawn* model (``Scene.drawn``, never stepped;
the renderer draws it into the frame). Each is *anchored* to a bowl, to the spoon's tray or to
the world, at a fixed offset in that frame, and follows its anchor after every control tick; the
skills re-anchor balls when they scoop, pour or spill (:mod:`quarc.sim.food`). The arm, the
spoon, the bowls, the door and the lift are simulated in both modes.
"""

from __future__ import annotations

import math

import numpy as np

from quarc.sim._mj import mujoco as _mujoco
from quarc.sim.scene import Scene
from quarc.sim.frames import SPOON_IN_HAND

mujoco = _mujoco()

WORLD_ANCHOR = -1
SPOON_ANCHOR = -2
#: Seconds per control tick, per mode: ``full`` commands the arm at 100 Hz; ``fast`` at 25 Hz,
#: the servo targets ramped linearly between the ticks' commands over the physics steps
#: (:meth:`Sim.step`), which tracks the path as closely as 100 Hz steps of the target did.
CONTROL_DT = {"fast": 0.04, "full": 0.01}
BALL_SPEED_CAP = 0.45  # m/s, full mode (see Sim._cap_ball_speed)
_CAP2 = BALL_SPEED_CAP ** 2


def _as_slice(idx):
    """``idx`` (ascending integers) as a slice when they are consecutive (cheaper to assign)."""
    if isinstance(idx, slice) or len(idx) == 0:
        return idx
    a, b = int(idx[0]), int(idx[-1])
    return slice(a, b + 1) if b - a + 1 == len(idx) else idx


def _runs(adr, stride: int) -> list[tuple[int, int]]:
    """``adr`` (ascending) as runs of addresses ``stride`` apart: [(first, count), ...]."""
    out: list[tuple[int, int]] = []
    for a in (int(x) for x in adr):
        if out and a == out[-1][0] + stride * out[-1][1]:
            out[-1] = (out[-1][0], out[-1][1] + 1)
        else:
            out.append((a, 1))
    return out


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
        self.fast = scene.physics == "fast"
        n = len(scene.balls.topping)
        self.n_balls = n
        self.anchor = np.full(n, WORLD_ANCHOR, dtype=np.int32)
        self.local = np.zeros((n, 3))
        self._groups = None
        self.sim_time = 0.0  # simulated seconds since construction (not reset)
        self.frame_hook = None  # called as hook(sim) every control tick (video)
        self._home_q = np.asarray(home_q, float)
        self.control_dt = CONTROL_DT[scene.physics]
        self.substeps = max(1, round(self.control_dt / self.m.opt.timestep))  # physics steps per control tick
        #: keep the contacts of every physics step of a tick (for :meth:`contacts`): set while a
        #: strike is armed (:class:`quarc.robot.collisions.Collisions`)
        self.watch = False
        self._seen: list[np.ndarray] = []  # contacts of the last tick's physics steps, while watched
        self._ramp: dict[int, np.ndarray] = {}  # the fractions of a tick's physics steps, by their number
        self._ball_blocks = self._block_views()
        self._setup_initial()
        self._initial = self._snapshot()

    def _block_views(self) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """Full mode: per run of consecutive ball free joints, views into ``d.qpos`` and
        ``d.qvel`` made once (the arrays stay where MuJoCo allocated them): the balls'
        positions (n, 3), their linear velocities (n, 3), and a buffer of n values."""
        h, d = self.h, self.d
        runs, qruns = _runs(h.ball_dadr, 6), _runs(h.ball_qadr, 7)
        if [n for _, n in qruns] != [n for _, n in runs]:
            raise AssertionError("ball joints: qpos and dof runs differ")
        return [(d.qpos[qa:qa + 7 * n].reshape(n, 7)[:, :3], d.qvel[a:a + 6 * n].reshape(n, 6)[:, :3], np.empty(n))
                for (a, n), (qa, _) in zip(runs, qruns)]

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
        if self.fast:
            self._anchor_initial_balls()
        mujoco.mj_forward(m, d)

    def _anchor_initial_balls(self) -> None:
        """Fast mode: every ball is anchored to the bowl it starts in."""
        h = self.h
        origin = self.scene.balls.origin
        idx = {b.color: k for k, b in enumerate(h.bowls)}
        pos = self._ball_pos()
        for i in range(self.n_balls):
            k = idx[origin[i]]
            self.anchor[i] = k
            self.local[i] = self.to_local(h.bowls[k].body, pos[h.ball_mocap[i]])

    def _ball_pos(self) -> np.ndarray:
        """Fast mode: the array of the drawn balls' positions (indexed by ``h.ball_mocap``)."""
        return self.drawn_data.mocap_pos if self.drawn_data is not None else self.d.mocap_pos

    def _snapshot(self):
        d, m = self.d, self.m
        balls = self._ball_pos().copy() if self.fast else None
        return (d.qpos.copy(), d.qvel.copy(), d.act.copy(), d.ctrl.copy(), d.mocap_pos.copy(), d.mocap_quat.copy(),
                d.eq_active.copy(), m.eq_data.copy(), self.anchor.copy(), self.local.copy(), balls)

    def reset(self) -> None:
        m, d = self.m, self.d
        qpos, qvel, act, ctrl, mpos, mquat, eqa, eqd, anc, loc, balls = self._initial
        mujoco.mj_resetData(m, d)
        d.qpos[:] = qpos
        d.qvel[:] = qvel
        d.act[:] = act
        d.ctrl[:] = ctrl
        d.mocap_pos[:] = mpos
        d.mocap_quat[:] = mquat
        d.eq_active[:] = eqa
        m.eq_data[:] = eqd
        self.anchor[:] = anc
        self.local[:] = loc
        self._seen.clear()
        if balls is not None:
            self._ball_pos()[:] = balls
        self._groups = None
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
        """Full mode: wake the balls ``idx`` (see :meth:`wake`). A ball at rest in a carried
        bowl may fall asleep while the bowl pauses; when the bowl is then lowered its support
        moves away without touching it and it would stay in the air."""
        if self.fast or not len(idx):
            return
        a = self.h.ball_dadr[np.asarray(idx, dtype=np.int64)]
        v = self.d.qvel[a]
        self.d.qvel[a[v == 0.0]] = -0.0

    def wake_balls_near(self, p, radius: float) -> None:
        """Full mode: wake the balls within ``radius`` of the point ``p``: those on the spoon's
        tray (see :meth:`wake_balls`). A ball at rest on the tray falls asleep while the spoon
        pauses; when the spoon then moves down it would stay in the air."""
        if self.fast or not self.n_balls:
            return
        p = np.asarray(p, dtype=float)
        r2 = radius * radius
        for pos, lin, s in self._ball_blocks:
            d = pos - p
            np.einsum("ij,ij->i", d, d, out=s)
            v = lin[:, 0]
            v[(s < r2) & (v == 0.0)] = -0.0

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
        tick are kept for :meth:`contacts`, so that a tick of several steps misses none. In
        ``full`` mode every ball's speed is capped after every physics step."""
        n = self.substeps if n is None else n
        m, d = self.m, self.d
        seen = self._seen
        seen.clear()
        watch = self.watch
        cap = not self.fast and self.n_balls
        ctrl = d.ctrl
        if ramp is not None:
            act, a, b = ramp
            act = _as_slice(act)
            a = np.asarray(a, dtype=float)
            fr = self._ramp.get(n)
            if fr is None:
                fr = self._ramp[n] = (np.arange(1, n + 1) / n)[:, None]
            targets = a + fr * (np.asarray(b, dtype=float) - a)  # np.outer's products, without its overhead
        for j in range(n):
            if ramp is not None:
                ctrl[act] = targets[j]
            mujoco.mj_step(m, d)
            if cap:
                self._cap_ball_speed()
            if watch and d.ncon:
                seen.append(np.array(d.contact.geom[:d.ncon], dtype=np.int32))
        self.sim_time += n * m.opt.timestep
        if self.fast:
            self.update_balls()

    def _cap_ball_speed(self) -> None:
        """Full mode: no ball moves faster than ``BALL_SPEED_CAP``. A ball squeezed between the
        spoon and a bowl is pushed out by MuJoCo's soft contacts at the speed its penetration
        implies (metres per second, enough to leave the bowl); real food gives way instead. The
        cap is the same device as a physics engine's maximum depenetration velocity."""
        for _, v, s in self._ball_blocks:  # views into d.qvel: no gathering, no new arrays
            np.einsum("ij,ij->i", v, v, out=s)
            if s.max() > _CAP2:
                fast = s > _CAP2
                v[fast] *= (BALL_SPEED_CAP / np.sqrt(s[fast]))[:, None]

    def _anchor_groups(self):
        """[body or None for the tray, ball indices, their mocap ids, the anchor's pose when
        they were last placed] per moving anchor."""
        if self._groups is None:
            h = self.h
            groups = []
            for k, b in enumerate(h.bowls):
                sel = np.flatnonzero(self.anchor == k)
                if sel.size:
                    groups.append([b.body, sel, h.ball_mocap[sel], None])
            sel = np.flatnonzero(self.anchor == SPOON_ANCHOR)
            if sel.size:
                groups.append([None, sel, h.ball_mocap[sel], None])
            self._groups = groups
        return self._groups

    def update_balls(self) -> None:
        """Fast mode: put every anchored ball where its anchor now is."""
        if not self.fast or not self.n_balls:
            return
        d = self.d
        out = self._ball_pos()
        for g in self._anchor_groups():
            body, sel, mocap, last = g
            if body is None:
                p, R = self.tray_frame()
            else:
                p, R = d.xpos[body], d.xmat[body].reshape(3, 3)
            key = p.tobytes() + R.tobytes()
            if key == last:
                continue  # the anchor has not moved: its balls are where they were put
            out[mocap] = self.local[sel] @ R.T + p
            g[3] = key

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
        if self.fast:
            return self._ball_pos()[self.h.ball_mocap]
        blocks = self._ball_blocks
        return blocks[0][0].copy() if len(blocks) == 1 else np.concatenate([b[0] for b in blocks])

    def place_ball(self, i: int, world_pos, anchor: int, vel=None) -> None:
        """Move ball ``i`` to ``world_pos`` and anchor it (fast mode) or teleport it (full mode)."""
        h = self.h
        p = np.asarray(world_pos, float)
        if self.fast:
            self._groups = None
            self.anchor[i] = anchor
            if anchor >= 0:
                self.local[i] = self.to_local(h.bowls[anchor].body, p)
            elif anchor == SPOON_ANCHOR:
                tp, R = self.tray_frame()
                self.local[i] = R.T @ (p - tp)
            else:
                self.local[i] = p
            self._ball_pos()[h.ball_mocap[i]] = p
        else:
            a = h.ball_qadr[i]
            self.d.qpos[a:a + 3] = p
            self.d.qpos[a + 3:a + 7] = (1, 0, 0, 0)
            v = h.ball_dadr[i]
            self.d.qvel[v:v + 6] = 0.0
            if vel is not None:
                self.d.qvel[v:v + 3] = vel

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
