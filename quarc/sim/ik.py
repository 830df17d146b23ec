"""Damped-least-squares inverse kinematics of the Panda hand, and following a path with it.

:class:`ArmIK` owns a small model of the arm alone (the same MJCF, mount and joint limits as the
scene's arm), so that IK never touches the simulation's data. ``solve`` moves the
``end_effector`` site to a pose (position in metres, orientation as a (w, x, y, z) quaternion)
from a start configuration, clamping to the joint limits at every iteration and pulling gently
towards a rest posture in the null space. ``follow`` samples a path of hand poses densely and
solves each sample from the previous solution: a path is feasible when every sample converges.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from quarc.sim._mj import mujoco as _mujoco
from quarc.sim.config import DEFAULT_CONFIG, SceneConfig
from quarc.sim.frames import angle_between, slerp
from quarc.sim.handles import as_slice
from quarc.sim.modes import FAST
from quarc.sim.pieces import ROBOT_PREFIX, add_robot, new_spec

mujoco = _mujoco()

ARM_JOINTS = tuple(f"robot:panda0_joint{i}" for i in range(1, 8))
SITE = "end_effector"
#: Rest posture (radians) with the hand pointing down; joint 1 is turned towards the target.
REST = np.array([0.0, -0.26, 0.0, -2.43, 0.0, 0.60, 0.0])
POS_TOL = 0.002  # m
ANG_TOL = math.radians(1.5)
LIMIT_MARGIN = 0.02  # rad kept clear of every joint limit
DAMPING = 0.05
SAMPLE_STEP = 0.01  # m between path samples
SAMPLE_TURN = math.radians(4.0)
_DAMP_FAR = np.eye(6) * DAMPING ** 2
_DAMP_NEAR = _DAMP_FAR * 0.04
_EYE7 = np.eye(7)


def _solver(name: str):
    """The gufunc :func:`numpy.linalg.solve` calls for a vector (``solve1``) or a matrix (``solve``)
    right-hand side, called directly: the same LAPACK solve, without the argument checks and the
    floating-point state numpy sets around it for every call (a third of the cost of a 6 x 6
    solve). A result that is not finite (or whose squares overflow) is solved again by
    :func:`numpy.linalg.solve`, which raises on a singular matrix as before (the damped matrices
    here never are)."""
    try:
        from numpy.linalg import _umath_linalg  # numpy's own gufuncs (numpy >= 1.8)

        gufunc = getattr(_umath_linalg, name)
    except (ImportError, AttributeError):  # pragma: no cover - another numpy layout
        return np.linalg.solve

    def solve(a, b):
        x = gufunc(a, b, signature="dd->d")
        flat = x.reshape(-1)  # a NaN or an infinity anywhere makes the sum of squares one too
        return x if math.isfinite(flat.dot(flat)) else np.linalg.solve(a, b)

    return solve


_solve_vec, _solve_mat = _solver("solve1"), _solver("solve")


@dataclass
class IKResult:
    q: np.ndarray
    ok: bool
    pos_err: float
    ang_err: float
    iterations: int


def _rotation_angle(rows) -> float:
    """The angle of the rotation matrix whose rows are ``rows`` (nested lists), 0 below 1e-9."""
    (r00, _, _), (_, r11, _), (_, _, r22) = rows
    ang = math.acos(max(-1.0, min(1.0, (r00 + r11 + r22 - 1.0) / 2.0)))
    return ang if ang >= 1e-9 else 0.0


def _rotvec(R: np.ndarray, rows, ang: float) -> np.ndarray:
    """Rotation vector (axis * angle) of the rotation matrix ``R`` (its rows ``rows``, its angle
    ``ang`` by :func:`_rotation_angle`)."""
    (_, r01, r02), (r10, _, r12), (r20, r21, _) = rows
    w = np.array([0.5 * (r21 - r12), 0.5 * (r02 - r20), 0.5 * (r10 - r01)])
    if ang == 0.0:
        return w
    s = math.sqrt(w.dot(w))
    if s < 1e-9:  # half a turn: axis from the diagonal
        k = int(np.argmax(np.diag(R)))
        axis = np.sqrt(np.maximum(0.0, (np.diag(R) + 1.0) / 2.0))
        axis[k] = math.copysign(axis[k], 1.0)
        return axis * ang
    return w / s * ang


def quat_to_mat(q) -> np.ndarray:
    m = np.zeros(9)
    mujoco.mju_quat2Mat(m, np.asarray(q, dtype=float))
    return m.reshape(3, 3)


class ArmIK:
    """IK on a private model of the arm (built with the scene's own ``add_robot``)."""

    def __init__(self, cfg: SceneConfig = DEFAULT_CONFIG):
        spec = new_spec(cfg, FAST)  # fast mode's options: this model is never stepped
        add_robot(spec, cfg)
        self.cfg = cfg
        self.model = spec.compile()
        m = self.model
        # nothing here collides or is constrained: skip those stages of every kinematics and
        # inverse-dynamics call (the results are the same bit for bit)
        D = mujoco.mjtDisableBit
        m.opt.disableflags |= int(D.mjDSBL_CONTACT) | int(D.mjDSBL_CONSTRAINT)
        self.data = mujoco.MjData(m)
        self.qadr = np.array([m.jnt_qposadr[m.joint(n).id] for n in _prefixed(ARM_JOINTS)])
        self.dadr = np.array([m.jnt_dofadr[m.joint(n).id] for n in _prefixed(ARM_JOINTS)])
        rng = np.array([m.jnt_range[m.joint(n).id] for n in _prefixed(ARM_JOINTS)])
        self.lo = rng[:, 0] + LIMIT_MARGIN
        self.hi = rng[:, 1] - LIMIT_MARGIN
        self.site = m.site(_prefixed((SITE,))[0]).id
        self._jac = np.zeros((6, m.nv))  # the site's Jacobian: position rows, then rotation rows
        self._jp, self._jr = self._jac[:3], self._jac[3:]
        # the arm's joints are the model's first: plain slices instead of index arrays (the same values)
        self._qsel = as_slice(self.qadr)
        self._dsel = as_slice(self.dadr)
        self.solves = 0
        self._at = None  # the configuration the private data's kinematics are at
        self._at_pose = None

    # -- forward kinematics -----------------------------------------------------------------
    def fk(self, q) -> tuple[np.ndarray, np.ndarray]:
        """Site position and orientation at ``q``; leaves the private data's kinematics (and
        the Jacobians') at ``q``. Repeated calls at the same ``q`` are answered from memory."""
        p, R = self._fk(q)
        return p.copy(), R.copy()

    def _fk(self, q) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`fk` without the copies (the arrays are replaced, never changed, by the next
        call at another configuration)."""
        q = np.asarray(q, dtype=float)
        key = q.tobytes()
        if self._at != key:
            d = self.data
            d.qpos[self._qsel] = q
            mujoco.mj_kinematics(self.model, d)
            mujoco.mj_comPos(self.model, d)
            self._remember(key)
        return self._at_pose

    def _remember(self, key: bytes) -> None:
        """The private data's kinematics are at the configuration whose bytes are ``key``."""
        d = self.data
        self._at = key
        self._at_pose = (d.site_xpos[self.site].copy(), d.site_xmat[self.site].reshape(3, 3).copy())

    def inverse_dynamics(self, q, qd, qdd) -> np.ndarray:
        """Joint torques (N m) that move the bare arm along (q, qd, qdd), its joint damping
        included (gravity is compensated on the arm's bodies)."""
        m, d = self.model, self.data
        q = np.asarray(q, dtype=float)
        d.qpos[self._qsel] = q
        d.qvel[self._dsel] = qd  # the fingers' velocities and accelerations stay zero
        d.qacc[self._dsel] = qdd
        mujoco.mj_inverse(m, d)  # runs the kinematics at q
        self._remember(q.tobytes())
        return d.qfrc_inverse[self.dadr]  # (an index array: a copy)

    def rest(self, x: float, y: float) -> np.ndarray:
        q = REST.copy()
        q[0] = math.atan2(y, x)
        return np.minimum(np.maximum(q, self.lo), self.hi)

    # -- inverse kinematics -----------------------------------------------------------------
    def solve(self, q0, pos, quat, iters: int = 60, rest=None, min_iters: int = 0) -> IKResult:
        self.solves += 1
        lo, hi = self.lo, self.hi
        q = np.minimum(np.maximum(np.array(q0, dtype=float), lo), hi)  # np.clip, without its overhead
        pt = np.asarray(pos, dtype=float)
        Rt = quat_to_mat(quat)
        ep_n = ang = float("inf")
        for it in range(iters + 1):
            p, R = self._fk(q)
            ep = pt - p
            M = Rt @ R.T  # the rotation still to make
            rows = M.tolist()
            ang = _rotation_angle(rows)
            ep_n = math.sqrt(ep.dot(ep))
            if ep_n < POS_TOL and ang < ANG_TOL and it >= min_iters:
                return IKResult(q, True, ep_n, ang, it)
            if it == iters:
                break
            er = _rotvec(M, rows, ang)  # (only where a step is taken)
            mujoco.mj_jacSite(self.model, self.data, self._jp, self._jr, self.site)
            J = self._jac[:, self.dadr]
            e = np.concatenate([ep, er])
            n = math.sqrt(e.dot(e))
            if n > 0.1:
                e *= 0.1 / n
            far = ep_n > 0.01 or ang > 0.05
            JJt = J @ J.T + (_DAMP_FAR if far else _DAMP_NEAR)
            dq = J.T @ _solve_vec(JJt, e)
            if far:  # pull towards the rest posture only while far from the target: the damped
                # projector is not an exact null space and would leave a small task error
                if rest is None:
                    rest = self.rest(pt[0], pt[1])
                null = _EYE7 - J.T @ _solve_mat(JJt, J)
                dq += null @ (0.05 * (rest - q))
            q = np.minimum(np.maximum(q + dq, lo), hi)
        return IKResult(q, False, ep_n, ang, iters)

    def follow(self, poses, q0=None, stop_on_failure: bool = True):
        """Solve densely along a polyline of hand poses ``[(pos, quat), ...]``.

        Returns ``(ok, samples)`` where ``samples`` is a list of ``(segment_index, t, q)``; with
        ``stop_on_failure`` the list ends at the first sample that does not converge.
        """
        first = poses[0]
        q = self.rest(first[0][0], first[0][1]) if q0 is None else np.asarray(q0, dtype=float)
        r = self.solve(q, first[0], first[1], iters=150)
        samples = [(0, 1.0, r.q)]
        ok = r.ok
        if not ok and stop_on_failure:
            return False, samples
        q = r.q
        for i in range(1, len(poses)):
            (p0, q0_), (p1, q1_) = poses[i - 1], poses[i]
            n = max(1, math.ceil(max(math.dist(p0, p1) / SAMPLE_STEP, angle_between(q0_, q1_) / SAMPLE_TURN)))
            for k in range(1, n + 1):
                t = k / n
                p = tuple(a + (b - a) * t for a, b in zip(p0, p1))
                r = self.solve(q, p, slerp(q0_, q1_, t), iters=40)
                samples.append((i, t, r.q))
                if not r.ok:
                    ok = False
                    if stop_on_failure:
                        return False, samples
                q = r.q
        return ok, samples


def _prefixed(names):
    return tuple(ROBOT_PREFIX + n for n in names)
