"""The shared executor: track a :class:`~quarc.skills.path.SkillPath` with the Panda in physics.

For each segment between waypoints the hand pose is interpolated (straight line, minimum-jerk
timing, slerp for the orientation) at the simulation's control rate (``Sim.control_dt``: 100 Hz
in ``full`` mode, 25 Hz in ``fast``); each sample is solved by damped-least-squares IK
(:class:`quarc.sim.ik.ArmIK`, warm-started from the previous sample) and sent to the arm's
position servos, and the torques of the arm's inverse dynamics along the sampled trajectory are
applied on top (computed-torque feed-forward), so the hand follows the path within millimetres
rather than lagging centimetres behind. ``full`` mode runs three 3.33 ms physics steps per sample;
``fast`` mode eight 5 ms steps with the servo targets ramped from one sample to the next, and
every path at twice the speed (the mode's ``tempo``, :mod:`quarc.sim.modes`). Before the path,
a transit brings the hand from where it is to the first waypoint through the safe height. Events fire when their waypoint is
reached; ``tick`` (the world's watcher) runs after every sample and may abort the rest of the
path.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from quarc.sim._mj import mujoco as _mujoco
from quarc.sim.frames import angle_between, slerp
from quarc.sim.handles import as_slice
from quarc.skills.common import ANGULAR_SPEED, LINEAR_SPEED, SAFE_HEIGHT
from quarc.skills.path import Event, Pose, SkillPath, hand_pose

mujoco = _mujoco()

STALL = 0.01  # m: an IK sample missing its target by more than this is not followed
MAX_JOINT_SPEED = 0.9  # rad/s, average over a segment (minimum-jerk peaks at 1.9x that)


@dataclass
class Run:
    """What happened when a path was executed."""

    sim_seconds: float = 0.0
    tracked: bool = True  # every IK sample converged
    worst_error: float = 0.0  # metres, largest IK position residual
    aborted: bool = False
    fired: list[Event] = field(default_factory=list)


def _minjerk(t: float) -> float:
    return t * t * t * (10 - 15 * t + 6 * t * t)


class Executor:
    def __init__(self, sim, ik, cfg):
        self.sim, self.ik, self.cfg = sim, ik, cfg
        m, h = sim.m, sim.h
        self.lo = m.actuator_ctrlrange[h.arm_act, 0]
        self.hi = m.actuator_ctrlrange[h.arm_act, 1]
        self.tray_offset = (cfg.spoon.tray_x, 0.0, -cfg.spoon.tray_z)
        # the arm's actuators and joints, and the fingers' actuators, as slices where consecutive
        # (every control tick reads and writes them)
        self._act, self._dof, self._fingers = as_slice(h.arm_act), as_slice(h.arm_dadr), as_slice(h.finger_act)
        self.reset()

    def reset(self) -> None:
        self.slow = 1.0
        self.min_iters = 0
        q = self.sim.arm_q()
        self.q_des = q
        self.qd_des = np.zeros(7)
        p, R = self.ik.fk(q)
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, R.reshape(9))
        self.pose = Pose(tuple(p), tuple(quat))
        self.gripper = float(self.sim.d.ctrl[self.sim.h.finger_act[0]])

    # -- planning the segments ------------------------------------------------------------------
    def _transit(self, first: Pose, slow: float = 1.0) -> list[tuple[Pose, float]]:
        """Poses (with durations) from the current pose to ``first`` through the safe height."""
        safe = self.cfg.table_top + SAFE_HEIGHT
        out: list[tuple[Pose, float]] = []
        cur = self.pose
        horiz = math.dist(cur.pos[:2], first.pos[:2])
        if horiz < 0.03 and angle_between(cur.quat, first.quat) < 0.2:
            out.append((first, self._time(cur, first) * slow))
            return out
        if cur.pos[2] < safe - 0.01:
            up = Pose((cur.pos[0], cur.pos[1], safe), cur.quat)
            out.append((up, self._time(cur, up) * slow))
            cur = up
        above = Pose((first.pos[0], first.pos[1], max(safe, first.pos[2])), first.quat)
        out.append((above, self._time(cur, above) * slow))
        if abs(above.pos[2] - first.pos[2]) > 0.005:
            out.append((first, self._time(above, first) * slow))
        return out

    @staticmethod
    def _time(a: Pose, b: Pose) -> float:
        return max(0.25, math.dist(a.pos, b.pos) / LINEAR_SPEED, angle_between(a.quat, b.quat) / ANGULAR_SPEED)

    # -- running ------------------------------------------------------------------------------------
    def run(self, path: SkillPath, on_event=None, tick=None, transit: bool = True, slow: float = 1.0,
            smooth: bool = False) -> Run:
        """Execute ``path``; ``slow`` > 1 stretches the transit and lowers the joint speed limit
        (the world passes 2 while the spoon carries food). ``smooth`` (also passed while the spoon
        carries food) refines the IK at every sample, so the commanded joints move at every
        sample: otherwise a sample whose pose is already within the IK tolerance keeps the
        previous joints and the next one makes up for it, a small joint step burst that the
        computed-torque feed-forward turns into a jolt of the hand."""
        run = Run()
        self.slow = slow
        self.min_iters = 1 if smooth else 0
        wps = path.waypoints
        if not wps:
            return run
        poses = [hand_pose(w, self.cfg.grip_depth, self.tray_offset) for w in wps]
        segments = []
        if transit:
            for pose, dur in self._transit(poses[0], slow):
                segments.append((pose, dur, None, None))
            segments[-1] = (poses[0], segments[-1][1], wps[0].gripper, wps[0].event)
            rest = range(1, len(wps))
        else:
            rest = range(len(wps))
        for i in rest:
            segments.append((poses[i], wps[i].duration, wps[i].gripper, wps[i].event))
        t0 = self.sim.sim_time
        tempo = self.sim.mode.tempo
        for target, dur, grip, event in segments:
            dur = dur * tempo
            if grip is not None:
                self.gripper = grip
            if self._segment(self.pose, target, dur, run, tick):
                run.aborted = True
                break
            self.pose = target
            if event:
                run.fired.append(event)
                if on_event is not None and on_event(event) == "abort":
                    run.aborted = True
                    break
        self.sim.d.qfrc_applied[self.sim.h.arm_dadr] = 0.0
        self.qd_des = np.zeros(7)
        run.sim_seconds = self.sim.sim_time - t0
        return run

    def _segment(self, a: Pose, b: Pose, duration: float, run: Run, tick) -> bool:
        sim = self.sim
        end = self.ik.solve(self.q_des, b.pos, b.quat, iters=60)
        if end.ok:  # no joint faster than MAX_JOINT_SPEED on average: food stays on the spoon
            duration = max(duration, float(np.abs(end.q - self.q_des).max()) * self.slow / MAX_JOINT_SPEED)
        dt = sim.control_dt
        ramp = sim.mode.ramp  # the servo targets move on between the commands (fast mode's 25 Hz)
        n = max(1, round(duration / dt))
        d = sim.d
        for k in range(1, n + 1):
            s = _minjerk(k / n)
            p = tuple(x + (y - x) * s for x, y in zip(a.pos, b.pos))
            q = slerp(a.quat, b.quat, s)
            r = self.ik.solve(self.q_des, p, q, iters=25, min_iters=self.min_iters)
            if not r.ok:
                run.tracked = False
                if r.pos_err > STALL:  # out of reach: the arm stops at the edge of its reach
                    r.q = self.q_des
            run.worst_error = max(run.worst_error, r.pos_err)
            qd = (r.q - self.q_des) / dt
            qdd = (qd - self.qd_des) / dt
            self.q_des, self.qd_des = r.q, qd
            target = np.minimum(np.maximum(r.q, self.lo), self.hi)
            d.qfrc_applied[self._dof] = self.ik.inverse_dynamics(r.q, qd, qdd)
            d.ctrl[self._fingers] = self.gripper
            if ramp:  # (the ramp starts from a copy of the controls: the tick writes them)
                sim.step(ramp=(self._act, d.ctrl[self._act].copy(), target))
            else:
                d.ctrl[self._act] = target
                sim.step()
            if tick is not None and tick() == "abort":
                self.pose = Pose(p, q)  # where the hand was sent last
                return True
        return False

    def hold(self, seconds: float, tick=None) -> None:
        """Keep the arm where it is for ``seconds`` (things settle)."""
        sim, h = self.sim, self.sim.h
        sim.d.ctrl[h.arm_act] = np.clip(self.q_des, self.lo, self.hi)
        sim.d.qfrc_applied[h.arm_dadr] = 0.0
        self.qd_des = np.zeros(7)
        for _ in range(max(1, round(seconds / sim.control_dt))):
            sim.step()
            if tick is not None:
                tick()
