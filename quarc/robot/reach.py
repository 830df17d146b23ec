"""Reachability and blocking from the robot's geometry: :class:`IKLayout`, the MuJoCo world's
:class:`~quarc.world.layout.Layout`.

- ``reachable(skill, x, y)``: the skill's own waypoint path for a bowl at (x, y) (the
  ``reach_path`` of its module in :mod:`quarc.skills`) is followed by damped-least-squares IK on the Panda within its joint
  limits; reachable when every sample converges (2 mm, 1.5 degrees).
- ``blocks_holder(x, y)``: the spoon's tray and neck, at the poses they pass through while
  ``grasp_spoon`` slides the spoon out of the pocket and lifts it (and ``put_spoon_back`` brings
  it in), would touch a bowl standing at (x, y) (exact distances between the spoon's and the
  bowl's collision geoms, ``mj_geomDistance``).
- ``blocks_door(x, y)``: the door leaf and handle, at every angle they pass through while
  opening (3 degree steps), would touch a bowl at (x, y).

Answers are cached by skill and position rounded to a millimetre; the engine is built once per
process and shared by every world. The calibration (spoon, paths, mount) that puts these
boundaries where the v1 answers need them is in ``docs/WORLD.md``, section "MuJoCo".
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass, field, replace

import numpy as np

from quarc.sim._mj import MJ_LOCK
from quarc.sim._mj import mujoco as _mujoco
from quarc.sim.config import DEFAULT_CONFIG, SceneConfig
from quarc.sim.frames import slerp
from quarc.sim.holder import stored_spoon_pose
from quarc.sim.ik import ArmIK
from quarc.sim.modes import FAST
from quarc.sim import pieces as P
from quarc.skills import grasp_spoon
from quarc.skills.path import SkillPath, hand_pose, spoon_of_hand
from quarc.skills.registry import implementations
from quarc.tasks.skills import kind
from quarc.world.layout import Layout

mujoco = _mujoco()

MARGIN = 0.001  # geoms closer than this count as touching


def skill_path(cfg: SceneConfig, skill: str, x: float, y: float) -> SkillPath | None:
    """The path ``skill`` follows for a bowl at (x, y), or None for skills whose reach is not
    decided by a bowl (the spoon, the door, the button, DONE)."""
    k = kind(skill)
    module = implementations().get(k) if k is not None else None
    reach_path = getattr(module, "reach_path", None)
    return None if reach_path is None else reach_path(cfg, x, y)


class ReachEngine:
    """IK along skill paths and the swept-geometry probes, with caches."""

    def __init__(self, cfg: SceneConfig = DEFAULT_CONFIG):
        self.cfg = cfg
        self.ik = ArmIK(cfg)
        self._reach: dict = {}
        self._holder: dict = {}
        self._door: dict = {}
        self._probe = None
        self.tray_offset = (cfg.spoon.tray_x, 0.0, -cfg.spoon.tray_z)

    # -- reach ------------------------------------------------------------------------------------
    def path_feasible(self, path: SkillPath) -> bool:
        poses = [hand_pose(w, self.cfg.grip_depth, self.tray_offset) for w in path.waypoints if w.check]
        if not poses:
            return True
        ok, _ = self.ik.follow([(p.pos, p.quat) for p in poses])
        return ok

    def reachable(self, skill: str, x: float, y: float) -> bool:
        key = (kind(skill), round(x, 3), round(y, 3))
        if key not in self._reach:
            path = skill_path(self.cfg, skill, key[1], key[2])
            self._reach[key] = True if path is None else self.path_feasible(path)
        return self._reach[key]

    # -- swept geometry ---------------------------------------------------------------------------
    def _probe_model(self):
        if self._probe is None:
            self._probe = _Probe(self.cfg)
        return self._probe

    def holder_blocked(self, x: float, y: float) -> bool:
        key = (round(x, 3), round(y, 3))
        if key not in self._holder:
            self._holder[key] = self._probe_model().spoon_hits(key[0], key[1])
        return self._holder[key]

    def door_blocked(self, x: float, y: float) -> bool:
        key = (round(x, 3), round(y, 3))
        if key not in self._door:
            self._door[key] = self._probe_model().door_hits(key[0], key[1])
        return self._door[key]


class _Probe:
    """A model with the spoon, the door and one bowl, posed by hand to measure distances."""

    def __init__(self, cfg: SceneConfig):
        self.cfg = cfg
        spec = P.new_spec(cfg, FAST)  # fast mode's options: this model is never stepped
        pos, quat = stored_spoon_pose(cfg)
        P.add_holder_and_spoon(spec, cfg, pos, quat)
        P.add_bowl(spec, cfg, "probe", 0.0, 0.0, "grey")
        P.add_dumbwaiter(spec, cfg)
        with MJ_LOCK:
            m = spec.compile()
        self.m, self.d = m, mujoco.MjData(m)
        body = lambda n: m.body(n).id  # noqa: E731
        self.spoon_q = m.jnt_qposadr[m.joint("spoon_free").id]
        self.bowl_q = m.jnt_qposadr[m.joint("bowl_probe_free").id]
        self.door_q = m.jnt_qposadr[m.joint("door_hinge").id]
        geoms = lambda b: np.array([g for g in range(m.ngeom) if m.geom_bodyid[g] == b and m.geom_contype[g]])  # noqa: E731
        self.spoon_geoms = geoms(body("spoon"))
        self.bowl_geoms = geoms(body("bowl_probe"))
        self.door_geoms = geoms(body("door"))
        self._fromto = np.zeros(6)
        self.spoon_poses = self._holder_sweep()

    def _holder_sweep(self):
        """Spoon poses (pos, quat) along the low part of grasp_spoon: slide out, then lift."""
        cfg = self.cfg
        wps = {w.label: w for w in grasp_spoon.path(cfg).waypoints}
        off = (cfg.spoon.tray_x, 0.0, -cfg.spoon.tray_z)
        hp = [hand_pose(wps[k], cfg.grip_depth, off) for k in ("close", "slide", "lift")]
        out = []
        for (a, b), n in (((hp[0], hp[1]), 24), ((hp[1], hp[2]), 20)):
            for i in range(n + 1):
                t = i / n
                p = tuple(u + (v - u) * t for u, v in zip(a.pos, b.pos))
                q = slerp(a.quat, b.quat, t)
                sp, sq = spoon_of_hand(p, q, cfg.grip_depth)
                if sp[2] - cfg.spoon.tray_z > cfg.table_top + cfg.bowl.height + 0.01:
                    break  # the tray is above every rim from here on
                out.append((sp, sq))
        return out

    def _place_bowl(self, x, y):
        self.d.qpos[self.bowl_q:self.bowl_q + 7] = (x, y, self.cfg.table_top, 1, 0, 0, 0)

    def _touch(self, geoms_a, geoms_b) -> bool:
        """Whether a geom of ``geoms_a`` is within ``MARGIN`` of one of ``geoms_b``: the exact
        distance only for pairs whose bounding spheres come that close (all pairs at once)."""
        m, d = self.m, self.d
        diff = d.geom_xpos[geoms_a][:, None, :] - d.geom_xpos[geoms_b][None, :, :]
        centres = np.sqrt(np.einsum("ijk,ijk->ij", diff, diff))
        near = centres <= m.geom_rbound[geoms_a][:, None] + m.geom_rbound[geoms_b][None, :] + MARGIN
        for i, j in zip(*np.nonzero(near)):
            if mujoco.mj_geomDistance(m, d, int(geoms_a[i]), int(geoms_b[j]), 0.05, self._fromto) < MARGIN:
                return True
        return False

    def spoon_hits(self, x: float, y: float) -> bool:
        hx, hy = self.cfg.holder_xy
        if math.hypot(x - hx, y - hy) > 0.35:
            return False
        self._place_bowl(x, y)
        for pos, quat in self.spoon_poses:
            self.d.qpos[self.spoon_q:self.spoon_q + 7] = (*pos, *quat)
            mujoco.mj_kinematics(self.m, self.d)
            if self._touch(self.spoon_geoms, self.bowl_geoms):
                return True
        return False

    def door_hits(self, x: float, y: float) -> bool:
        hx, hy = self.cfg.hinge_xy
        if math.hypot(x - hx, y - hy) > self.cfg.door_width + 0.2:
            return False
        self._place_bowl(x, y)
        n = 30
        for i in range(n + 1):
            self.d.qpos[self.door_q] = self.cfg.door_open_angle * i / n
            mujoco.mj_kinematics(self.m, self.d)
            if self._touch(self.door_geoms, self.bowl_geoms):
                return True
        return False


_ENGINES = threading.local()  # an engine poses its own MjData: one per thread (episodes may run in threads)


_ENGINES_PER_THREAD = 8  # distinct scene geometries a thread keeps engines for (the oldest goes first)


def _same_geometry(a: SceneConfig, b: SceneConfig) -> bool:
    """Whether two configurations describe the same scene; the image size is not geometry."""
    return a is b or replace(a, width=b.width, height=b.height) == b


def engine(cfg: SceneConfig = DEFAULT_CONFIG) -> ReachEngine:
    """The thread's engine for the geometry of ``cfg`` (built on first use). Worlds made for
    another image size share it, so its model and its caches of reach and probe results serve
    every episode the thread runs."""
    engines: list[tuple[SceneConfig, ReachEngine]] = _ENGINES.__dict__.setdefault("engines", [])
    for i, (c, e) in enumerate(engines):
        if _same_geometry(c, cfg):
            if i:
                engines.insert(0, engines.pop(i))
            return e
    e = ReachEngine(cfg)
    engines.insert(0, (cfg, e))
    del engines[_ENGINES_PER_THREAD:]
    return e


@dataclass(frozen=True)
class IKLayout(Layout):
    """The layout of the MuJoCo world: furniture as in :class:`Layout`, checks from geometry."""

    cfg: SceneConfig = field(default=DEFAULT_CONFIG, compare=False, repr=False)

    @property
    def engine(self) -> ReachEngine:
        return engine(self.cfg)

    def reachable(self, skill: str, x: float, y: float) -> bool:
        return self.engine.reachable(skill, x, y)

    def blocks_holder(self, x: float, y: float) -> bool:
        return self.engine.holder_blocked(x, y)

    def blocks_door(self, x: float, y: float) -> bool:
        return self.engine.door_blocked(x, y)


def ik_layout(cfg: SceneConfig = DEFAULT_CONFIG) -> IKLayout:
    return IKLayout(cfg=cfg)
