"""The two physics modes, each one object, chosen once by name when a world is built.

``full`` simulates every topping ball as a free body: the spoon really scoops and pours them.
``fast`` does not simulate the balls: they are mocap bodies of a second, drawn-only model
(``Scene.drawn``, never stepped; the renderer adds its geoms to each frame), each *anchored* to
a bowl, to the spoon's tray or to the world at a fixed offset in that frame, and the skills move
them (:class:`DrawnBalls`). The arm, the spoon, the bowls, the door and the lift are simulated in
both.

Everything that differs between the modes is here, behind one interface: :class:`PhysicsMode`
(the simulator's options, where the balls are built and how their handles are found, the control
rate, the tempo of the paths and the settling after a skill, the faults a world executes) and
:class:`Balls`, what it makes for a running :class:`~quarc.sim.physics.Sim` (how balls are read,
placed, woken and capped, and how the skills' food moves happen: capture, pour, a fallen bowl's
spill, a fault's fall back). The simulator's modules call these instead of testing the mode;
:func:`physics_mode` is the only place that reads a mode's name.
"""

from __future__ import annotations

import math
import weakref
from abc import ABC, abstractmethod
from typing import Callable

import numpy as np

from quarc.errors import UnknownNameError
from quarc.sim import food as F
from quarc.sim import handles as H
from quarc.sim import pieces as P
from quarc.sim._mj import mujoco as _mujoco
from quarc.sim.physics import SPOON_ANCHOR, WORLD_ANCHOR
from quarc.sim.piles import slots
from quarc.world.faults import FAULTS

mujoco = _mujoco()

#: The mode of a world built without one.
DEFAULT_MODE = "fast"
BALL_SPEED_CAP = 0.45  # m/s, full mode (see BodyBalls.cap_speed)
_CAP2 = BALL_SPEED_CAP ** 2
SPOON_CAPACITY = 8  # fast mode: balls a scoop captures onto the tray


class Balls(ABC):
    """The topping balls of one running simulation, as its mode keeps them."""

    #: how far above the table scripted food is set (a flick, a missed drop): 0 where it is
    #: placed at rest, more where physics lets it fall
    table_lift: float
    #: called after every physics step (None: nothing to do)
    per_step: Callable[[], None] | None
    #: called after every control tick (None: nothing to do)
    after_tick: Callable[[], None] | None

    @property
    def sim(self):
        """The simulation whose balls these are. It holds them, and they hold it weakly, so that a
        world closed is freed at once, without the garbage collector (a pool of worlds builds
        and drops worlds while episodes run, quarc.eval.pool)."""
        return self._sim()

    def __getstate__(self) -> dict:  # a copy (a saved world's, quarc.robot.world) holds its copy of the simulation
        state = dict(self.__dict__)
        state["_sim"] = self._sim()
        return state

    def __setstate__(self, state: dict) -> None:
        state = dict(state)
        state["_sim"] = weakref.ref(state["_sim"])
        self.__dict__.update(state)

    @abstractmethod
    def setup(self) -> None:
        """At the initial configuration, before it is kept for :meth:`snapshot`."""

    @abstractmethod
    def positions(self) -> np.ndarray:
        """(n, 3) world positions of the balls (n > 0)."""

    @abstractmethod
    def place(self, i: int, p: np.ndarray, anchor: int, vel=None) -> None:
        """Ball ``i`` at world ``p``, anchored to ``anchor`` (a bowl index, ``SPOON_ANCHOR`` or
        ``WORLD_ANCHOR``) where the mode anchors balls; ``vel``: its velocity where it moves."""

    @abstractmethod
    def snapshot(self):
        """What :meth:`restore` needs besides MuJoCo's data."""

    @abstractmethod
    def restore(self, snap) -> None:
        """Back to a :meth:`snapshot` (after the MuJoCo data is restored)."""

    def rebind(self) -> None:
        """After this object was copied beside the simulation's MuJoCo data (a world's saved state
        restored, :meth:`quarc.robot.world.MujocoWorld.restore_state`): make again whatever views
        it keeps into that data. Nothing to make by default."""

    @abstractmethod
    def wake(self, idx) -> None:
        """The balls ``idx`` must not sleep now (those in a carried bowl)."""

    @abstractmethod
    def wake_near(self, p, radius: float) -> None:
        """The balls within ``radius`` of ``p`` must not sleep now (those on the tray)."""

    @abstractmethod
    def capture(self, k: int) -> list[int]:
        """The tray has swept through bowl ``k``: the balls that now ride on it by script."""

    @abstractmethod
    def pour(self) -> tuple[int | None, list[int]]:
        """The tray is tipped: (the bowl under its tip, the balls put there or on the table) by script."""

    @abstractmethod
    def spill_bowl(self, k: int, direction) -> list[int]:
        """Bowl ``k`` fell over towards ``direction``: the balls laid on the table by script."""

    @abstractmethod
    def fall_back(self, balls: list[int], k: int) -> None:
        """Balls of the spoon fall back into bowl ``k`` (an injected short or empty scoop)."""


class PhysicsMode(ABC):
    """What differs between the physics modes, for building a scene and for running it."""

    name: str
    #: s per physics step
    timestep: float
    #: s per control tick (the arm's commands)
    control_dt: float
    #: s the world lets things settle after each skill
    settle: float
    #: waypoint and transit durations are multiplied by this (the joint speed limit stays)
    tempo: float
    #: the servo targets move on linearly between the ticks' commands, over the physics steps
    ramp: bool
    #: while the spoon carries food, transits take longer and the IK refines every sample
    careful_with_food: bool
    #: the faults (:data:`quarc.world.faults.FAULTS`) a world executes in this mode
    faults: tuple[str, ...] = tuple(FAULTS)

    @abstractmethod
    def configure(self, option) -> None:
        """The solver's settings on a spec's ``option``."""

    @abstractmethod
    def drawn_spec(self):
        """The spec the balls are drawn in, apart from the simulated model, or None."""

    @abstractmethod
    def add_balls(self, spec, cfg, start: int, positions, color: str) -> int:
        """Balls of one topping at world ``positions`` (see :mod:`quarc.sim.pieces`); the next index."""

    @abstractmethod
    def ball_handles(self, model, drawn, n_balls: int, owner: np.ndarray) -> H.BallHandles:
        """The balls' ids and addresses (``owner``: the geoms' owners, marked where balls collide)."""

    @abstractmethod
    def balls(self, sim) -> Balls:
        """The balls of the running simulation ``sim``."""

    def __repr__(self) -> str:
        return f"PhysicsMode({self.name!r})"


# --- fast ------------------------------------------------------------------------------------------
class DrawnBalls(Balls):
    """Fast mode: every ball follows its anchor after every control tick; the skills re-anchor
    balls when they scoop, pour or spill."""

    table_lift = 0.0
    per_step = None

    def __init__(self, sim):
        self._sim = weakref.ref(sim)  # (the simulation holds its balls: no reference cycle, see Balls.sim)
        n = sim.n_balls
        self.anchor = np.full(n, WORLD_ANCHOR, dtype=np.int32)
        self.local = np.zeros((n, 3))
        self._groups = None

    @property
    def after_tick(self):
        return self.update if len(self.anchor) else None

    def _pos(self) -> np.ndarray:
        """The array of the drawn balls' positions (indexed by ``h.ball_mocap``)."""
        sim = self.sim
        return sim.drawn_data.mocap_pos if sim.drawn_data is not None else sim.d.mocap_pos

    def setup(self) -> None:
        """Every ball is anchored to the bowl it starts in."""
        sim = self.sim
        h = sim.h
        origin = sim.scene.balls.origin
        idx = {b.color: k for k, b in enumerate(h.bowls)}
        pos = self._pos()
        for i in range(sim.n_balls):
            k = idx[origin[i]]
            self.anchor[i] = k
            self.local[i] = sim.to_local(h.bowls[k].body, pos[h.ball_mocap[i]])

    def positions(self) -> np.ndarray:
        return self._pos()[self.sim.h.ball_mocap]

    def place(self, i: int, p: np.ndarray, anchor: int, vel=None) -> None:
        sim = self.sim
        h = sim.h
        self._groups = None
        self.anchor[i] = anchor
        if anchor >= 0:
            self.local[i] = sim.to_local(h.bowls[anchor].body, p)
        elif anchor == SPOON_ANCHOR:
            tp, R = sim.tray_frame()
            self.local[i] = R.T @ (p - tp)
        else:
            self.local[i] = p
        self._pos()[h.ball_mocap[i]] = p

    def snapshot(self):
        return self.anchor.copy(), self.local.copy(), self._pos().copy()

    def restore(self, snap) -> None:
        anc, loc, balls = snap
        self.anchor[:] = anc
        self.local[:] = loc
        self._pos()[:] = balls
        self._groups = None

    def wake(self, idx) -> None:
        pass  # nothing sleeps: the balls are not simulated

    def wake_near(self, p, radius: float) -> None:
        pass

    def _anchor_groups(self):
        """[body or None for the tray, ball indices, their mocap ids, the anchor's pose when
        they were last placed] per moving anchor."""
        if self._groups is None:
            h = self.sim.h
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

    def update(self) -> None:
        """Put every anchored ball where its anchor now is."""
        sim = self.sim
        d = sim.d
        out = self._pos()
        for g in self._anchor_groups():
            body, sel, mocap, last = g
            if body is None:
                p, R = sim.tray_frame()
            else:
                p, R = d.xpos[body], d.xmat[body].reshape(3, 3)
            key = p.tobytes() + R.tobytes()
            if key == last:
                continue  # the anchor has not moved: its balls are where they were put
            out[mocap] = self.local[sel] @ R.T + p
            g[3] = key

    def free_slots(self, k: int, n: int) -> list[np.ndarray]:
        """World positions of ``n`` free slots of bowl ``k`` (lowest first)."""
        sim = self.sim
        cfg = sim.cfg
        b = sim.h.bowls[k]
        floor = cfg.bowl.tofu_height if b.tofu else 0.0
        cand = np.array(slots(cfg.bowl, cfg.ball_radius, floor))
        taken = self.local[self.anchor == k]
        if len(taken):
            dist = np.linalg.norm(cand[:, None, :] - taken[None, :, :], axis=2).min(axis=1)
            cand = cand[dist > 1.6 * cfg.ball_radius]
        cand = cand[:n]
        R = sim.d.xmat[b.body].reshape(3, 3)
        return [sim.d.xpos[b.body] + R @ c for c in cand]

    def capture(self, k: int) -> list[int]:
        """Balls of bowl ``k`` the tray has swept through (at most ``SPOON_CAPACITY``, the
        nearest) ride on fixed places of the tray."""
        sim = self.sim
        sel = np.flatnonzero(self.anchor == k)
        if not sel.size:
            return []
        tp, R = sim.tray_frame()
        P_ = sim.ball_positions()[sel]
        L = (P_ - tp) @ R  # in the tray frame: x along the tray (tip +x), sweep came along +x
        band = (np.abs(L[:, 1]) < sim.cfg.spoon.tray_width / 2 + 0.01) & (L[:, 0] > -0.03) & (L[:, 0] < 0.09)
        cand = sel[band]
        if not cand.size:
            return []
        order = np.argsort(np.linalg.norm(sim.ball_positions()[cand] - tp, axis=1))
        chosen = [int(i) for i in cand[order][:SPOON_CAPACITY]]
        places = F.tray_places(sim)
        for i, lp in zip(chosen, places):
            sim.place_ball(i, tp + R @ np.array(lp), SPOON_ANCHOR)
        return chosen

    def pour(self) -> tuple[int | None, list[int]]:
        """The tray's balls into the free slots of the bowl under the tray's tip, the rest (or
        all, with no bowl there) on the table under it."""
        sim = self.sim
        on = [int(i) for i in np.flatnonzero(self.anchor == SPOON_ANCHOR)]
        if not on:
            return None, []
        tp, R = sim.tray_frame()
        tip = tp + R @ np.array([sim.cfg.spoon.tray_length / 2, 0.0, 0.0])
        k = F.bowl_under(sim, tip)
        if k is not None:
            spots = self.free_slots(k, len(on))
            for i, p in zip(on, spots):
                sim.place_ball(i, p, k)
            rest = on[len(spots):]
            if not rest:
                return k, on
            on = rest
        for i, p in zip(on, F.table_spots(sim, tip[:2], len(on))):
            sim.place_ball(i, p, WORLD_ANCHOR)
        return k, on

    def spill_bowl(self, k: int, direction) -> list[int]:
        """The balls of a bowl that fell over lie on the table beyond its rim."""
        sim = self.sim
        sel = [int(i) for i in np.flatnonzero(self.anchor == k)]
        c = sim.d.xpos[sim.h.bowls[k].body]
        centre = (c[0] + direction[0] * 0.16, c[1] + direction[1] * 0.16)
        for i, p in zip(sel, F.table_spots(sim, centre, len(sel))):
            sim.place_ball(i, p, WORLD_ANCHOR)
        return sel

    def fall_back(self, balls: list[int], k: int) -> None:
        """Onto free places of the bowl's pile."""
        if not balls:
            return
        for i, p in zip(balls, self.free_slots(k, len(balls))):
            self.sim.place_ball(i, p, k)


class FastPhysics(PhysicsMode):
    """The balls drawn and moved by the skills; everything else simulated at 25 Hz control."""

    name = "fast"
    #: what ``fast`` simulates (the arm's servos, the welds of 10 ms, bowls on the table and the
    #: door) is stable and tracks as well at 5 ms as at 2 ms
    timestep = 0.005
    #: 25 Hz, the servo targets ramped linearly between the ticks' commands over the physics
    #: steps, which tracks the path as closely as 100 Hz steps of the target did
    control_dt = 0.04
    settle = 0.1
    #: every path runs twice as fast: the balls ride on the tray however it moves, and the
    #: pauses and slow lifts that let them settle in ``full`` physics change nothing here
    tempo = 0.5
    ramp = True
    careful_with_food = False

    def configure(self, option) -> None:
        option.solver = mujoco.mjtSolver.mjSOL_NEWTON
        option.iterations = 20

    def drawn_spec(self):
        return P.new_drawn_spec()

    def add_balls(self, spec, cfg, start: int, positions, color: str) -> int:
        return P.add_drawn_balls(spec, cfg, start, positions, color)

    def ball_handles(self, model, drawn, n_balls: int, owner: np.ndarray) -> H.BallHandles:
        return H.drawn_ball_handles(model if drawn is None else drawn, n_balls)

    def balls(self, sim) -> Balls:
        return DrawnBalls(sim)


# --- full ------------------------------------------------------------------------------------------
def _runs(adr, stride: int) -> list[tuple[int, int]]:
    """``adr`` (ascending) as runs of addresses ``stride`` apart: [(first, count), ...]."""
    out: list[tuple[int, int]] = []
    for a in (int(x) for x in adr):
        if out and a == out[-1][0] + stride * out[-1][1]:
            out[-1] = (out[-1][0], out[-1][1] + 1)
        else:
            out.append((a, 1))
    return out


class BodyBalls(Balls):
    """Full mode: every ball a free body that physics moves; the skills' food moves happen by
    themselves, scripted food is set just above where it lands and falls."""

    table_lift = 0.004
    after_tick = None

    def __init__(self, sim):
        self._sim = weakref.ref(sim)  # (the simulation holds its balls: no reference cycle, see Balls.sim)
        self.blocks = self._block_views()
        self._any = bool(sim.n_balls)

    @property
    def per_step(self):
        return self.cap_speed if self._any else None

    def rebind(self) -> None:
        self.blocks = self._block_views()

    def _block_views(self) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """Per run of consecutive ball free joints, views into ``d.qpos`` and ``d.qvel`` made
        once (the arrays stay where MuJoCo allocated them): the balls' positions (n, 3), their
        linear velocities (n, 3), and a buffer of n values."""
        h, d = self.sim.h, self.sim.d
        runs, qruns = _runs(h.ball_dadr, 6), _runs(h.ball_qadr, 7)
        if [n for _, n in qruns] != [n for _, n in runs]:
            raise AssertionError("ball joints: qpos and dof runs differ")
        return [(d.qpos[qa:qa + 7 * n].reshape(n, 7)[:, :3], d.qvel[a:a + 6 * n].reshape(n, 6)[:, :3], np.empty(n))
                for (a, n), (qa, _) in zip(runs, qruns)]

    def setup(self) -> None:
        pass  # the balls start where the scene put them

    def positions(self) -> np.ndarray:
        blocks = self.blocks
        return blocks[0][0].copy() if len(blocks) == 1 else np.concatenate([b[0] for b in blocks])

    def place(self, i: int, p: np.ndarray, anchor: int, vel=None) -> None:
        """A teleport, at rest or at ``vel``; physics moves it from there."""
        h, d = self.sim.h, self.sim.d
        a = h.ball_qadr[i]
        d.qpos[a:a + 3] = p
        d.qpos[a + 3:a + 7] = (1, 0, 0, 0)
        v = h.ball_dadr[i]
        d.qvel[v:v + 6] = 0.0
        if vel is not None:
            d.qvel[v:v + 3] = vel

    def snapshot(self):
        return None  # the balls are MuJoCo's data

    def restore(self, snap) -> None:
        pass

    def wake(self, idx) -> None:
        """A ball at rest in a carried bowl may fall asleep while the bowl pauses; when the bowl
        is then lowered its support moves away without touching it and it would stay in the air
        (writing -0.0 to a velocity wakes it and changes nothing else)."""
        if not len(idx):
            return
        d = self.sim.d
        a = self.sim.h.ball_dadr[np.asarray(idx, dtype=np.int64)]
        v = d.qvel[a]
        d.qvel[a[v == 0.0]] = -0.0

    def wake_near(self, p, radius: float) -> None:
        """A ball at rest on the tray falls asleep while the spoon pauses; when the spoon then
        moves down it would stay in the air."""
        if not self.sim.n_balls:
            return
        p = np.asarray(p, dtype=float)
        r2 = radius * radius
        for pos, lin, s in self.blocks:
            d = pos - p
            np.einsum("ij,ij->i", d, d, out=s)
            v = lin[:, 0]
            v[(s < r2) & (v == 0.0)] = -0.0

    def cap_speed(self) -> None:
        """No ball moves faster than ``BALL_SPEED_CAP``. A ball squeezed between the spoon and
        a bowl is pushed out by MuJoCo's soft contacts at the speed its penetration implies
        (metres per second, enough to leave the bowl); real food gives way instead. The cap is
        the same device as a physics engine's maximum depenetration velocity."""
        for _, v, s in self.blocks:  # views into d.qvel: no gathering, no new arrays
            np.einsum("ij,ij->i", v, v, out=s)
            if s.max() > _CAP2:
                over = s > _CAP2
                v[over] *= (BALL_SPEED_CAP / np.sqrt(s[over]))[:, None]

    def capture(self, k: int) -> list[int]:
        return []  # the tray scoops them

    def pour(self) -> tuple[int | None, list[int]]:
        return None, []  # they fall off the tipped tray

    def spill_bowl(self, k: int, direction) -> list[int]:
        return []  # they fall out of the toppling bowl

    def fall_back(self, balls: list[int], k: int) -> None:
        """Just above the bowl's pile, in rings; physics drops them."""
        if not balls:
            return
        sim = self.sim
        cfg = sim.cfg
        c = sim.d.xpos[sim.h.bowls[k].body]
        d = 2 * cfg.ball_radius + 0.002
        z = c[2] + cfg.bowl.height + cfg.ball_radius + 0.004
        for n, i in enumerate(balls):
            ring, j = divmod(n, 6)
            a = j * math.pi / 3 + ring * 0.5
            rad = d * (ring % 2 + 0.5) if n else 0.0
            sim.place_ball(i, (c[0] + rad * math.cos(a), c[1] + rad * math.sin(a), z + d * (ring // 2)), WORLD_ANCHOR)


class FullPhysics(PhysicsMode):
    """Every ball a body: the spoon scoops, carries and pours them in physics."""

    name = "full"
    #: three steps per 100 Hz control tick (2 ms until 2026-12-18, then 2.5 ms;
    #: docs/PERFORMANCE.md, "Cheaper `full` physics"): MuJoCo raises a contact's time constant
    #: to twice the step (after mixing the two geoms' ``solref``), so the balls' 4 ms contacts
    #: with each other are 6.7 ms; at 5 ms steps (10 ms contacts) a ball fell off the spoon in
    #: one reference in about 150
    timestep = 1 / 300
    control_dt = 0.01
    settle = 0.5
    tempo = 1.0
    ramp = False
    careful_with_food = True

    def configure(self, option) -> None:
        option.solver = mujoco.mjtSolver.mjSOL_CG
        # elliptic friction cones: a ball contact (rolling friction, condim 6) is 6 constraint
        # rows instead of a pyramid's 10
        option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
        option.iterations = 30
        option.ls_iterations = 10
        option.tolerance = 1e-6

    def drawn_spec(self):
        return None

    def add_balls(self, spec, cfg, start: int, positions, color: str) -> int:
        return P.add_free_balls(spec, cfg, start, positions, color)

    def ball_handles(self, model, drawn, n_balls: int, owner: np.ndarray) -> H.BallHandles:
        return H.free_ball_handles(model, n_balls, owner)

    def balls(self, sim) -> Balls:
        return BodyBalls(sim)


FAST, FULL = FastPhysics(), FullPhysics()
MODES: dict[str, PhysicsMode] = {m.name: m for m in (FAST, FULL)}


def physics_mode(name: str | PhysicsMode) -> PhysicsMode:
    """The mode called ``name`` (``fast`` or ``full``; a mode is returned as it is)."""
    if isinstance(name, PhysicsMode):
        return name
    mode = MODES.get(name) if isinstance(name, str) else None
    if mode is None:
        raise UnknownNameError("physics mode", str(name), list(MODES))
    return mode
