"""``MujocoWorld``: the QuARC scene in MuJoCo behind the world interface of
:mod:`quarc.world.interface`, so that the judge, the planners and the CLI run unchanged on it.

``check(skill)`` evaluates the skill's spec (:mod:`quarc.world.specs`, as the symbolic world
does) on the state read off the physics, with :class:`~quarc.robot.reach.IKLayout` answering
reach and blocking from the robot's geometry. ``execute(skill)`` takes the course the spec
chooses, feasible or not: no effect, or the skill's module (:mod:`quarc.skills`) runs it, its
path tracked by the arm in physics, and what happens (food scooped, carried and dropped; bowls
knocked over by the spoon, the door or a carried bowl; spills) is read back from the simulation.

Two physics modes, the same scene and images: ``full`` simulates every ball as a body; ``fast``
moves the balls with the skills and simulates everything else. The mode is chosen once, by name,
when the world is built (:func:`quarc.sim.modes.physics_mode`); the simulator asks it what
differs (:mod:`quarc.sim.modes`).
"""

from __future__ import annotations

import copy
import time
from dataclasses import replace

import numpy as np

from quarc.sim._mj import mujoco as _mujoco
from quarc.sim.config import DEFAULT_CONFIG, SceneConfig
from quarc.sim.food import TofuPiece
from quarc.sim.frames import hand_down
from quarc.sim.modes import DEFAULT_MODE, physics_mode
from quarc.sim.observe import Ledger
from quarc.sim.physics import Sim
from quarc.sim.render import Renderer, VideoWriter
from quarc.sim.scene import build_scene
from quarc.sim.visibility import bowl_pixels
from quarc.skills.registry import implementation
from quarc.robot.collisions import Collisions
from quarc.robot.events import Events
from quarc.robot.executor import Executor
from quarc.robot.memory import Memory, StateView
from quarc.robot.reach import IKLayout, engine
from quarc.robot.ticks import Ticker
from quarc.robot.toolkit import Toolkit
from quarc.tasks.model import Task
from quarc.world.affordance import Affordance
from quarc.world.dynamics import Outcome
from quarc.world.interface import World
from quarc.world.preconditions import check
from quarc.world.specs import attempt
from quarc.world.state import WorldState

mujoco = _mujoco()

HOME_HAND = (0.33, -0.05, 0.30)  # hand position at the start (x, y, height above the table)


class MujocoWorld(World):
    """Implements :class:`quarc.world.interface.World` on MuJoCo.

    ``physics``: ``fast`` or ``full`` (:mod:`quarc.sim.modes`). ``width``/``height``: default
    image size of :meth:`render` (the paper's 1920x1080). ``video``: path of an mp4 to record the episode
    into (``video_fps``, ``video_size``); see also :meth:`record_video`.
    """

    name = "mujoco"
    takes_faults = True  # executes the fault courses of --faults (quarc.world.faults.install)
    renders = True  # render() returns the camera image
    records_video = True  # record_video() / stop_video(): --video
    run_settings = ("physics",)  # what it takes of a run's settings (quarc.world.worlds.create_for_run)
    saves_state = True  # save_state() / restore_state(): a pool of worlds serves many episodes (quarc.eval.pool)
    #: what a world of its own costs an episode in flight, MB (measured by ``quarc bench sweep`` at
    #: 32 in flight, 960x540, fast: 119-131): with $QUARC_WORLDS unset, a run whose worlds would take
    #: more than half the machine's memory shares a pool of them (quarc.eval.pool.pool_size)
    world_mb = 130.0
    #: a pool of them keeps each in a simulator process (quarc.eval.pool.worlds_in_processes): a
    #: skill is tens of ms of IK and control Python, which one process's GIL would serialize with
    #: the episodes' own (docs/PERFORMANCE.md)
    pool_processes = True

    def __init__(self, task: Task, physics: str = DEFAULT_MODE, width: int | None = None, height: int | None = None,
                 cfg: SceneConfig | None = None, video: str | None = None, video_fps: int = 25,
                 video_size: tuple[int, int] = (960, 540)):
        self.task = task
        cfg = cfg or DEFAULT_CONFIG
        if width or height:
            w, h = width or cfg.width, height or cfg.height
            cfg = replace(cfg, width=max(w, 16), height=max(h, 16))
        self.cfg = cfg
        self.physics = physics
        self.mode = physics_mode(physics)  # the one choice of the mode: the simulator asks it
        self.layout = IKLayout(cfg=cfg)
        self.scene = build_scene(task, self.mode, cfg)
        eng = engine(cfg)
        self.ik = eng.ik
        home = self.ik.solve(self.ik.rest(HOME_HAND[0], HOME_HAND[1]),
                             (HOME_HAND[0], HOME_HAND[1], cfg.table_top + HOME_HAND[2]), hand_down(0.0), iters=200).q
        self.sim = Sim(self.scene, home)
        self._contype = self.sim.m.geom_contype.copy()
        self._conaffinity = self.sim.m.geom_conaffinity.copy()
        self.executor = Executor(self.sim, self.ik, cfg)
        self.tofu = TofuPiece(self.sim, self.scene.handles.tofu_mocap)
        self.view = StateView(self.sim, self.tofu)
        self.collisions = Collisions(self.sim, self.view, self.tofu)
        self.events = Events(self.sim, self.view, self.tofu)
        self.ticker = Ticker(self.sim, self.view, self.collisions, self.events, self.tofu)
        self.toolkit = Toolkit(self.sim, self.executor, self.view, self.collisions, self.events, self.ticker, self.tofu)
        self._renderer: Renderer | None = None
        self._video: VideoWriter | None = None
        self._video_next = 0.0
        self.faults = None  # the episode's FaultPlan (quarc.world.faults.install), if any
        self.stats = {"skills": 0, "sim_s": 0.0, "wall_s": 0.0, "mujoco_warnings": 0}
        self.reset()
        if video:
            self.record_video(video, video_fps, video_size)

    @classmethod
    def faults_taken(cls, settings) -> tuple[str, ...]:
        """The faults its episodes execute with the run ``settings``: as the physics mode says."""
        return physics_mode(settings.get("physics", DEFAULT_MODE)).faults

    @classmethod
    def scene_of(cls, task: Task):
        return task.bowls  # the scene is built from the bowls alone (quarc.sim.scene.build_scene)

    # -- the World interface ----------------------------------------------------------------------
    def reset(self) -> WorldState:
        self.sim.m.geom_contype[:] = self._contype
        self.sim.m.geom_conaffinity[:] = self._conaffinity
        self.sim.reset()
        self.tofu.reset()
        self.executor.reset()
        self.view.reset(Memory(Ledger(last_bowl=list(self.scene.balls.origin))))
        self.collisions.reset()
        self.events.reset()
        return self.state

    @property
    def state(self) -> WorldState:
        return self.view.state

    def check(self, skill: str) -> Affordance:
        return check(self.state, skill, self.layout)

    def execute(self, skill: str) -> Outcome:
        t0 = time.perf_counter()
        s0 = self.state
        spec, sit, aff, course = attempt(skill, s0, self.layout)
        if self.faults is not None and spec is not None:
            course = self.faults.strike(sit, aff, course)
        sim_t0 = self.sim.sim_time
        if spec is not None and spec.tally is not None:
            self.toolkit.tally(spec.tally)
        self.toolkit.fault_unstruck = False
        if course.no_effect:
            effect, no_effect = course.effect, True
        else:
            effect, no_effect = implementation(spec.name).run(self.toolkit, sit, course), False
        if self.toolkit.fault_unstruck and self.faults is not None:
            self.faults.withdraw()
        if self.sim.sim_time > sim_t0:
            self.executor.hold(self.mode.settle, tick=self.ticker)
        self.view.invalidate()
        s1 = self.state
        self.view.settle_spills()  # what lies on the table now stays spilled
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

    def visible_food(self, width: int | None = None, height: int | None = None) -> dict[str, dict]:
        """Per bowl colour, what the camera shows of its food in the image :meth:`render` would
        give now (``width`` x ``height``, default the world's image size): pixels of its balls
        (each ball counted for the bowl it started in), of its floor and of its walls, and its
        ``fill``, the share of its visible inside that food covers (:mod:`quarc.sim.visibility`).
        The task checks reach it through the worlds registry (``quarc.world.perceptible``)."""
        if self._renderer is None:
            self._renderer = Renderer(self.sim.m, self.scene.handles.camera, drawn=(self.sim.drawn, self.sim.drawn_data))
        mujoco.mj_kinematics(self.sim.m, self.sim.d)
        seg, owner = self._renderer.segment(self.sim.d, width or self.cfg.width, height or self.cfg.height)
        px = bowl_pixels(seg, owner, self.sim.m, self.sim.drawn, [b.color for b in self.task.bowls],
                         self.scene.balls.origin)
        return {c: p.to_dict() for c, p in px.items()}

    def close(self) -> None:
        self.stop_video()
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    # -- saving and restoring (quarc.eval.pool) ------------------------------------------------------
    def _pinned(self) -> dict:
        """What a saved state leaves out, by name: what a world built for the same task and physics
        holds the same (compiled models, handles, reach engine, renderer), and the MuJoCo data,
        saved apart (:func:`_save_data`). The episode's faults are the pool's to give back."""
        sim = self.sim
        return {"world": self, "task": self.task, "cfg": self.cfg, "layout": self.layout, "scene": self.scene,
                "ik": self.ik, "model": sim.m, "data": sim.d, "drawn": sim.drawn, "drawn_data": sim.drawn_data,
                "handles": sim.h, "renderer": self._renderer, "contype": self._contype,
                "conaffinity": self._conaffinity}

    def save_state(self) -> "_Saved":
        """All that an episode needs to go on exactly from here in another world built for the same
        task and physics (:meth:`restore_state`): the MuJoCo data of the scene and of the drawn
        balls, the model's fields the skills change (welds, collision masks), and the world's own
        bookkeeping (spills, loads, door, events, the robot's targets...), without the scene."""
        if self._video is not None:
            raise RuntimeError("a world that records a video cannot be saved")
        pins = {k: _Pin(k) for k, v in self._pinned().items() if v is not None}
        memo = {id(v): pins[k] for k, v in self._pinned().items() if v is not None}
        own = {k: v for k, v in self.__dict__.items() if k not in _NOT_SAVED}
        m = self.sim.m
        return _Saved(copy.deepcopy(own, memo), tuple(pins.values()), _save_data(m, self.sim.d),
                      _save_data(self.sim.drawn, self.sim.drawn_data) if self.sim.drawn_data is not None else None,
                      {f: getattr(m, f).copy() for f in _MODEL_FIELDS})

    def restore_state(self, saved: "_Saved") -> None:
        """Put this world (built for the task and physics of the saved one) in the state of
        :meth:`save_state`; what follows is what would have followed in the saved world."""
        m, d, faults = self.sim.m, self.sim.d, self.faults
        pinned = self._pinned()
        memo = {id(p): pinned[p.name] for p in saved.pins}
        self.__dict__.update(copy.deepcopy(saved.own, memo))
        self.faults = faults
        for f, v in saved.model.items():
            getattr(m, f)[:] = v
        _load_data(m, d, saved.data)
        if saved.drawn is not None:
            _load_data(self.sim.drawn, self.sim.drawn_data, saved.drawn)
        self.sim.balls.rebind()  # views into the data's positions and velocities (full physics)

    # -- video --------------------------------------------------------------------------------------
    @property
    def renderer(self) -> Renderer | None:
        """The renderer of the camera (None until the first image, and after :meth:`close`)."""
        return self._renderer

    def record_video(self, path, fps: int = 25, size: tuple[int, int] = (960, 540)) -> None:
        """Record every following skill into an mp4 at ``path`` (closed by :meth:`stop_video`)."""
        self.stop_video()
        self._video = VideoWriter(path, fps, size)
        self._video_next = self.sim.sim_time
        self._video.add(self.render(*size))
        self.ticker.frame = self._video_frame

    def stop_video(self) -> str | None:
        if self._video is None:
            return None
        self._video.close()
        path, self._video = self._video.path, None
        self.ticker.frame = None
        return path

    def _video_frame(self) -> None:
        if self.sim.sim_time + 1e-9 >= self._video_next:
            self._video.add(self.render(*self._video.size))
            self._video_next += 1.0 / self._video.fps


#: Attributes of a world that its saved state leaves out (pinned, or the episode's).
_NOT_SAVED = ("task", "cfg", "layout", "scene", "ik", "_renderer", "_video", "faults", "_contype", "_conaffinity")
#: The model's fields that the skills change (welds' poses; collision masks while a bowl is carried).
_MODEL_FIELDS = ("eq_data", "geom_contype", "geom_conaffinity")


class _Pin:
    """A place holder, in a saved world, for an object the restoring world has its own of."""

    def __init__(self, name: str):
        self.name = name

    def __deepcopy__(self, memo):
        return memo.get(id(self), self)


class _Saved:
    __slots__ = ("own", "pins", "data", "drawn", "model")

    def __init__(self, own, pins, data, drawn, model):
        self.own, self.pins, self.data, self.drawn, self.model = own, pins, data, drawn, model


_DATA_FIELDS: dict = {}  # the model's sizes -> the names of its data's fixed-size arrays
_STATE = mujoco.mjtState.mjSTATE_INTEGRATION


def _fixed_arrays(m) -> tuple[str, ...]:
    """The arrays of an MjData of ``m`` that do not live in its arena (their size is the model's:
    positions, velocities, derived poses, the islands asleep...); the arena's (contacts,
    constraints), empty in a new MjData, are made again from the state (:func:`_load_data`)."""
    key = (m.nq, m.nv, m.nu, m.na, m.nbody, m.ngeom, m.nsite, m.nmocap, m.neq, m.ntendon, m.nsensordata)
    names = _DATA_FIELDS.get(key)
    if names is None:
        d = mujoco.MjData(m)
        names = _DATA_FIELDS[key] = tuple(n for n in dir(d) if not n.startswith("_")
                                          and isinstance(getattr(d, n, None), np.ndarray) and getattr(d, n).size)
    return names


def _save_data(m, d) -> tuple:
    """``d``'s MuJoCo state (``mj_getState``, the integration spec: time, positions, velocities,
    actuation, controls, applied forces, equality activations, mocap poses, warm start) and a
    copy of its fixed-size arrays (derived quantities and the sleeping islands, which no state
    spec of MuJoCo 4.0.1 holds), with its warning counters."""
    state = np.empty(mujoco.mj_stateSize(m, _STATE))
    mujoco.mj_getState(m, d, state, _STATE)
    arrays = {n: getattr(d, n).copy() for n in _fixed_arrays(m)}
    warnings = [(w.number, w.lastinfo) for w in d.warning]
    return state, arrays, {n: getattr(d, n) for n in _SCALARS}, warnings


def _load_data(m, d, saved: tuple) -> None:
    state, arrays, scalars, warnings = saved
    mujoco.mj_setState(m, d, state, _STATE)
    for n, v in arrays.items():
        getattr(d, n)[...] = v
    for n, v in scalars.items():
        setattr(d, n, v)
    mujoco.mj_forward(m, d)  # the arena (contacts, constraints, islands) for this state and its sleeping trees
    for n, v in arrays.items():  # the derived quantities as the saved world left them (its last step's)
        if n not in _ISLANDS:
            getattr(d, n)[...] = v
    for w, (number, last) in zip(d.warning, warnings):
        w.number, w.lastinfo = number, last


#: The data's counts of what is awake, and its flags of what was computed (with the arrays, the sleeping trees).
_SCALARS = ("nbody_awake", "nparent_awake", "ntree_awake", "nv_awake", "flg_energypos", "flg_energyvel",
            "flg_rnepost", "flg_subtreevel", "efm_active")
#: Arrays that mj_forward derives from the sleeping trees with the arena's islands (kept as it makes them).
_ISLANDS = ("body_awake", "body_awake_ind", "dof_awake_ind", "parent_awake_ind", "tree_awake", "dof_island",
            "tree_island", "map_dof2idof", "map_idof2dof", "map_itree2tree", "bvh_active")
