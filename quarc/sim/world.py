"""``MujocoWorld``: the QuARC scene in MuJoCo behind the world interface of
:mod:`quarc.world.interface`, so that the judge, the planners and the CLI run unchanged on it.

``check(skill)`` evaluates the same preconditions as the symbolic world
(:func:`quarc.world.preconditions.check`) on the state read off the physics, with
:class:`~quarc.sim.reach.IKLayout` answering reach and blocking from the robot's geometry.
``execute(skill)`` runs the skill's module (:mod:`quarc.skills`): its path is tracked by the arm
in physics, and what happens (food scooped, carried and dropped; bowls knocked over by the spoon,
the door or a carried bowl; spills) is read back from the simulation. An infeasible skill is
executed anyway with the physical outcome of :mod:`quarc.world.dynamics` (``docs/WORLD.md``).

Two physics modes, the same scene and images: ``full`` simulates every ball as a body; ``fast``
moves the balls with the skills (:mod:`quarc.sim.food`) and simulates everything else.
"""

from __future__ import annotations

import math
import time
from dataclasses import replace

import numpy as np

from quarc.sim._mj import mujoco as _mujoco
from quarc.sim import food as F
from quarc.sim.config import DEFAULT_CONFIG, SceneConfig
from quarc.sim.handles import DOOR_OWNER, SPOON_OWNER
from quarc.sim.pieces import BALL
from quarc.sim.observe import SPOON, Ledger, read_state
from quarc.sim.physics import Sim
from quarc.sim.reach import IKLayout, engine
from quarc.sim.render import Renderer, VideoWriter
from quarc.sim.scene import build_scene, stored_spoon_pose
from quarc.skills import registry
from quarc.skills.executor import Executor, Run
from quarc.skills.frames import hand_down
from quarc.tasks.model import TOFU, Task
from quarc.world.dynamics import Outcome
from quarc.world.preconditions import Affordance, check
from quarc.world.state import WorldState

mujoco = _mujoco()

HOME_HAND = (0.33, -0.05, 0.30)  # hand position at the start (x, y, height above the table)
TOPPLE_TIME = 0.4  # s for a struck bowl to fall over
TOPPLE_ANGLE = math.radians(100)
SETTLE = {"fast": 0.1, "full": 0.5}  # s of settling after each skill
TRAY_REACH = 0.06  # m: full mode keeps the balls this close to the tray centre awake (the tray's corners are 4.5 cm out)
CAREFUL = 2.0  # transits take this much longer while the spoon carries food


class MujocoWorld:
    """Implements :class:`quarc.world.interface.World` on MuJoCo.

    ``physics``: ``fast`` or ``full``. ``width``/``height``: default image size of
    :meth:`render` (the paper's 1920x1080). ``video``: path of an mp4 to record the episode
    into (``video_fps``, ``video_size``); see also :meth:`record_video`.
    """

    name = "mujoco"

    def __init__(self, task: Task, physics: str = "fast", width: int | None = None, height: int | None = None,
                 cfg: SceneConfig | None = None, video: str | None = None, video_fps: int = 25,
                 video_size: tuple[int, int] = (960, 540)):
        self.task = task
        cfg = cfg or DEFAULT_CONFIG
        if width or height:
            w, h = width or cfg.width, height or cfg.height
            cfg = replace(cfg, width=max(w, 16), height=max(h, 16))
        self.cfg = cfg
        self.physics = physics
        self.layout = IKLayout(cfg=cfg)
        self.scene = build_scene(task, physics, cfg)
        eng = engine(cfg)
        self.ik = eng.ik
        home = self.ik.solve(self.ik.rest(HOME_HAND[0], HOME_HAND[1]),
                             (HOME_HAND[0], HOME_HAND[1], cfg.table_top + HOME_HAND[2]), hand_down(0.0), iters=200).q
        self.sim = Sim(self.scene, home)
        self._contype = self.sim.m.geom_contype.copy()
        self._conaffinity = self.sim.m.geom_conaffinity.copy()
        self.executor = Executor(self.sim, self.ik, cfg)
        self.tofu = F.TofuPiece(self.sim, self.scene.handles.tofu_mocap)
        self._renderer: Renderer | None = None
        self._video: VideoWriter | None = None
        self._video_next = 0.0
        self.stats = {"skills": 0, "sim_s": 0.0, "wall_s": 0.0, "mujoco_warnings": 0}
        self.reset()
        if video:
            self.record_video(video, video_fps, video_size)

    # -- the World interface ----------------------------------------------------------------------
    def reset(self) -> WorldState:
        self.sim.m.geom_contype[:] = self._contype
        self.sim.m.geom_conaffinity[:] = self._conaffinity
        self.sim.reset()
        self.tofu.reset()
        self.executor.reset()
        self.ledger = Ledger(last_bowl=list(self.scene.balls.origin))
        self.hand_at: str | None = None
        self._carried: set[int] = set()
        self._carried_balls = np.zeros(0, dtype=np.int64)  # full mode: the balls in the carried bowls
        self._exempt: set[int] = set()
        self._strike: tuple[str, str] | None = None  # (policy, cause) while a path runs
        self._toppling: dict[int, tuple] = {}
        self._knocked: set[int] = set()
        self._lift_t0: float | None = None
        self._target: int | None = None
        self._struck: list[int] = []
        self._dirty = True
        self._state: WorldState | None = None
        self._where = None
        return self.state

    @property
    def state(self) -> WorldState:
        if self._dirty or self._state is None:
            mujoco.mj_kinematics(self.sim.m, self.sim.d)
            self._state, self._where = read_state(self.sim, self.ledger, self.hand_at, self.tofu)
            self._dirty = False
        return self._state

    def check(self, skill: str) -> Affordance:
        return check(self.state, skill, self.layout)

    def execute(self, skill: str) -> Outcome:
        t0 = time.perf_counter()
        s0 = self.state
        aff = check(s0, skill, self.layout)
        sim_t0 = self.sim.sim_time
        module = registry.module_for(skill)
        if module is None:
            effect, no_effect = f"no effect: {skill!r} is not a skill", True
        else:
            effect, no_effect = module.run(self, aff, skill)
        if self.sim.sim_time > sim_t0:
            self.executor.hold(SETTLE[self.physics], tick=self._tick)
        self._dirty = True
        s1 = self.state
        knocked = tuple(c for c in s1.knocked if c not in s0.knocked)
        spilled = len(s1.spills) > len(s0.spills)
        self.stats["skills"] += 1
        self.stats["mujoco_warnings"] = int(sum(w.number for w in self.sim.d.warning))
        self.stats["sim_s"] += self.sim.sim_time - sim_t0
        self.stats["wall_s"] += time.perf_counter() - t0
        return Outcome(skill, aff, effect, no_effect=no_effect, spilled=spilled, knocked=knocked)

    def render(self, width: int | None = None, height: int | None = None) -> np.ndarray:
        if self._renderer is None:
            self._renderer = Renderer(self.sim.m, self.scene.handles.camera, drawn=(self.sim.drawn, self.sim.drawn_data))
        mujoco.mj_kinematics(self.sim.m, self.sim.d)
        return self._renderer.render(self.sim.d, width or self.cfg.width, height or self.cfg.height)

    def close(self) -> None:
        self.stop_video()
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    # -- video --------------------------------------------------------------------------------------
    def record_video(self, path, fps: int = 25, size: tuple[int, int] = (960, 540)) -> None:
        """Record every following skill into an mp4 at ``path`` (closed by :meth:`stop_video`)."""
        self.stop_video()
        self._video = VideoWriter(path, fps, size)
        self._video_next = self.sim.sim_time
        self._video.add(self.render(*size))

    def stop_video(self) -> str | None:
        if self._video is None:
            return None
        self._video.close()
        path, self._video = self._video.path, None
        return path

    # -- what the skill modules use ---------------------------------------------------------------------
    def bowl_index(self, color: str) -> int:
        for k, b in enumerate(self.scene.handles.bowls):
            if b.color == color:
                return k
        raise KeyError(color)

    def bowl_xy(self, color: str) -> tuple[float, float]:
        b = self.state.bowl(color)
        return (b.x, b.y)

    def follow(self, path, target: str | None = None, strike: tuple[str, str] | None = None,
               on_event=None) -> Run:
        """Track ``path``; ``target`` is the bowl the skill works on (the spoon may touch it);
        ``strike``: (policy, cause) for a bowl the spoon, the door or a carried bowl runs into:
        policy ``knock`` knocks it over and goes on, ``knock-carried`` knocks the carried bowl
        over and stops."""
        self._target = self.bowl_index(target) if target else None
        self._exempt = {self._target} if self._target is not None else set()
        self._strike = strike
        self._struck = []

        def handle(ev):
            r = self._event(ev)
            if on_event is not None:
                r2 = on_event(ev)
                r = r2 or r
            return r

        food = self.state.load is not None and not self.sim.fast  # fast mode: the balls ride on the tray however it moves
        slow = CAREFUL if food else 1.0
        try:
            run = self.executor.run(path, on_event=handle, tick=self._tick, slow=slow, smooth=food)
            if run.aborted:  # the arm backs off upwards
                from quarc.skills.common import SAFE_HEIGHT, hand_wp
                from quarc.skills.path import SkillPath

                p, _ = self.sim.hand_pose()
                yaw = math.atan2(self.sim.d.site_xmat[self.scene.handles.ee_site][3],
                                 self.sim.d.site_xmat[self.scene.handles.ee_site][0])
                up = hand_wp((float(p[0]), float(p[1]), self.cfg.table_top + SAFE_HEIGHT), yaw, 0.6)
                self.executor.run(SkillPath("retreat", (up,)), tick=self._tick, transit=False)
            if self._toppling:  # let whatever was hit finish falling
                t_end = max(t0 for t0, *_ in self._toppling.values()) + TOPPLE_TIME
                self.executor.hold(max(0.0, t_end - self.sim.sim_time) + 0.02, tick=self._tick)
            return run
        finally:
            self._strike = None
            self._dirty = True

    def struck(self) -> tuple[str, ...]:
        """Colours of the bowls the last :meth:`follow` ran into, in order."""
        return tuple(dict.fromkeys(self.scene.handles.bowls[k].color for k in self._struck))

    def context(self, where: str, cause: str) -> None:
        """Where and why balls that end on the table from now on were lost."""
        self._read()  # attribute what is loose already to the previous context
        self.ledger.context = (where, cause, self.ledger.next())

    def containers(self) -> np.ndarray:
        self._read()
        return self._where

    def _read(self) -> None:
        self._dirty = True
        _ = self.state

    def spoon_load(self) -> dict[int, str]:
        """The balls on the spoon now, each with the bowl it was scooped from."""
        where = self.containers()
        return {int(i): self.ledger.last_bowl[i] for i in np.flatnonzero(where == SPOON)}

    def record_transfers(self, before: dict[int, str], tofu_source: str | None) -> list[str]:
        """A transfer for every (source, target, topping) of the balls that were on the spoon
        (``before``, from :meth:`spoon_load`) and now lie in a bowl; returns the target colours."""
        from quarc.world.state import Transfer

        where = self.containers()
        info = self.scene.balls
        groups: dict[tuple[str, str, str], int] = {}
        for i, src in before.items():
            k = int(where[i])
            if k >= 0 and k not in self._knocked:
                key = (src, self.scene.handles.bowls[k].color, info.topping[i])
                groups[key] = groups.get(key, 0) + 1

        for (src, tgt, top), n in groups.items():
            self.ledger.transfers.append(Transfer(src, tgt, top, n))
        if tofu_source is not None and self.tofu.anchor is not None and self.tofu.anchor >= 0:
            tgt = self.scene.handles.bowls[self.tofu.anchor].color
            self.ledger.transfers.append(Transfer(tofu_source, tgt, TOFU, 1))
            groups[(tofu_source, tgt, TOFU)] = 1
        self._dirty = True
        return sorted({k[1] for k in groups})

    def knock(self, k: int, cause: str, away=None) -> None:
        """Bowl ``k`` is hit: it falls over (scripted: a weld turns it onto its side in
        ``TOPPLE_TIME``), its food is spilled."""
        if k in self._knocked:
            return
        sim, h = self.sim, self.scene.handles
        b = h.bowls[k]
        where = self.containers()
        s = self.state
        bs = s.bowl(b.color)
        what = f"the {b.color} bowl"
        if bs is not None and bs.has_food:
            what += f" and its {TOFU if bs.tofu else ', '.join(t for t, _ in bs.contents)}"
        self.ledger.knocks[b.color] = (self.ledger.next(), what, cause)
        for i in np.flatnonzero(where == k):
            self.ledger.loose[int(i)] = (self.ledger.order, "", f"knock:{b.color}", -1)
        if sim.welded(b.weld):
            sim.release(b.weld)
        self._carried.discard(k)
        c = sim.d.xpos[b.body].copy()
        if away is None:
            n = math.hypot(c[0], c[1]) or 1.0
            away = (c[0] / n, c[1] / n)
        a = np.array([away[0], away[1], 0.0])
        a /= np.linalg.norm(a) or 1.0
        pivot = c + a * (self.cfg.bowl.rim_radius - 0.004)
        axis = np.cross([0.0, 0.0, 1.0], a)
        p0, q0 = sim.body_pose(b.body)
        self._toppling[k] = (sim.sim_time, pivot, axis, p0, q0)
        sim.weld_to_world(b.fixed, b.body)
        # a fallen bowl is part of the spill: food still meets it, nothing else does
        g = list(b.geoms)
        sim.m.geom_contype[g] = 0
        sim.m.geom_conaffinity[g] = BALL
        self._knocked.add(k)
        F.spill_bowl(sim, k, a)
        if self.hand_at == b.color:
            self.hand_at = None
        if self.tofu.anchor == k:
            self.tofu.to_table(c[:2] + a[:2] * 0.15)

    def _note_carried_balls(self, where: np.ndarray) -> None:
        """Remember which balls (``where``: their containers now) lie in the carried bowls: the
        tick keeps them awake in ``full`` mode."""
        self._carried_balls = np.flatnonzero(np.isin(where, list(self._carried)))

    # -- per control tick ---------------------------------------------------------------------------------
    def _tick(self):
        sim = self.sim
        out = None
        if self._strike is not None:
            out = self._check_strikes()
        for k, (t0, pivot, axis, p0, q0) in list(self._toppling.items()):
            f = min(1.0, (sim.sim_time - t0) / TOPPLE_TIME)
            ang = TOPPLE_ANGLE * (f * f * (3 - 2 * f))
            rq = np.zeros(4)
            mujoco.mju_axisAngle2Quat(rq, axis, ang)
            pos = np.zeros(3)
            mujoco.mju_rotVecQuat(pos, p0 - pivot, rq)
            q = np.zeros(4)
            mujoco.mju_mulQuat(q, rq, q0)
            b = self.scene.handles.bowls[k]
            sim._set_weld(b.fixed, pos + pivot + np.array([0, 0, 0.004 * math.sin(ang)]), q)
            sim.wake(b.body)
            if f >= 1.0:
                del self._toppling[k]
        if self._lift_t0 is not None:
            from quarc.skills.start_dumbwaiter import LIFT_TIME

            f = min(1.0, (sim.sim_time - self._lift_t0) / LIFT_TIME)
            sim.d.ctrl[self.scene.handles.lift_act] = self.cfg.lift_travel * f * f * (3 - 2 * f)
            if f < 1.0:
                sim.wake(self.scene.handles.lift_body)
        if self._carried and len(self._carried_balls):
            sim.wake_balls(self._carried_balls)
        if sim.welded(self.scene.handles.weld_spoon_hand):  # acts in full mode only
            sim.wake_balls_near(sim.d.site_xpos[self.scene.handles.spoon_tray_site], TRAY_REACH)
        self.tofu.update()
        if self._video is not None and sim.sim_time + 1e-9 >= self._video_next:
            self._video.add(self.render(*self._video.size))
            self._video_next += 1.0 / self._video.fps
        return out

    def _check_strikes(self):
        policy, cause = self._strike
        owner = self.scene.handles.geom_owner
        con = self.sim.contacts()
        if not len(con):
            return None
        o = owner[con]
        spoon_in_hand = self.sim.welded(self.scene.handles.weld_spoon_hand)
        for (a, b), (ga, gb) in zip(o, con):
            for hit, by, g in ((a, b, ga), (b, a, gb)):
                if hit < 0 or hit >= 100 or hit in self._knocked or hit in self._exempt:
                    continue
                striker = (by == DOOR_OWNER or (by == SPOON_OWNER and spoon_in_hand)
                           or (0 <= by < 100 and by in self._carried))
                if not striker or hit in self._carried:
                    continue
                if policy == "knock-carried" and by == DOOR_OWNER:
                    continue
                c = self.sim.d.xpos[self.scene.handles.bowls[hit].body]
                p = self.sim.d.geom_xpos[gb if g == ga else ga]
                away = (c[0] - p[0], c[1] - p[1])
                self.knock(int(hit), cause, away)
                self._struck.append(int(hit))
            if policy == "knock-carried":
                for car, by in ((a, b), (b, a)):
                    if 0 <= car < 100 and car in self._carried and by == DOOR_OWNER:
                        self.knock(int(car), cause, (0.0, -1.0))
                        self._struck.append(int(car))
                        return "abort"
        return None

    # -- events -----------------------------------------------------------------------------------------
    def _event(self, ev: str):
        sim, h = self.sim, self.scene.handles
        k = self._target
        if ev == "attach_spoon":
            sim.attach_spoon()
        elif ev == "stow_spoon":
            pos, quat = stored_spoon_pose(self.cfg)
            sim.stow_spoon(pos, quat)
        elif ev == "attach_bowl" and k is not None:
            sim.weld_current(h.bowls[k].weld, h.hand_body, h.bowls[k].body)
            self._carried.add(k)
            self._note_carried_balls(self.containers())
        elif ev == "release_bowl" and k is not None:
            sim.release(h.bowls[k].weld)
            self._carried.discard(k)
            self._note_carried_balls(self.containers())
        elif ev == "attach_door":
            sim.weld_current(h.weld_door_hand, h.hand_body, h.door_body)
        elif ev == "release_door":
            sim.release(h.weld_door_hand)
        elif ev == "capture" and k is not None:
            if h.bowls[k].tofu:
                self.tofu.to_spoon(h.bowls[k].color)
            else:
                F.capture(sim, k)
        elif ev in ("pour", "dump"):
            F.pour(sim)
            if self.tofu.on_spoon():
                tp, R = sim.tray_frame()
                under = F.bowl_under(sim, tp)
                if under is not None:
                    self.tofu.to_bowl(under)
                else:
                    self.tofu.to_table(tp[:2])
                    self.ledger.tofu_spills.append((self.ledger.next(), *self.ledger.context))
        elif ev == "contact_rim" and k is not None:
            if h.bowls[k].tofu:
                self.ledger.tofu_spills.append((self.ledger.next(), *self.ledger.context))
            else:
                F.flick(sim, k, self.containers())
        elif ev == "press":
            if self._lift_t0 is None:
                self._lift_t0 = sim.sim_time
        return None
