"""The stepping of :class:`quarc.sim.physics.Sim` on tiny scenes: contacts kept over a tick's
physics steps, the balls' speed cap, the views of the balls' coordinates, waking near the tray."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

pytest.importorskip("mujoco")

from helpers import bowl, task  # noqa: E402

from quarc.sim.modes import BALL_SPEED_CAP  # noqa: E402
from quarc.sim.physics import unique_pairs  # noqa: E402


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 40), st.integers(0, 40)), min_size=1, max_size=60))
def test_unique_pairs_is_numpys_unique_rows(rows):
    a = np.array(rows, dtype=np.int32)
    got = unique_pairs(a, 41)
    want = np.unique(a, axis=0)
    assert got.dtype == a.dtype and np.array_equal(got, want)


@pytest.fixture(scope="module")
def full_world():
    from quarc.robot.world import MujocoWorld

    w = MujocoWorld(task([bowl("red", 0.42, -0.10, "mung beans", 400), bowl("blue", 0.45, 0.12, "mung beans", 200)],
                         ["DONE"]), "full", 160, 90)
    yield w
    w.close()


def test_full_mode_steps_and_ticks(full_world):
    sim = full_world.sim
    assert sim.control_dt == pytest.approx(0.01) and sim.substeps == 3
    assert sim.m.opt.timestep == pytest.approx(1 / 300)


def test_ball_views_follow_the_simulation(full_world):
    sim = full_world.sim
    h = sim.h
    sim.reset()
    for _ in range(3):
        sim.step()
    gathered = sim.d.qpos[h.ball_qadr[:, None] + np.arange(3)]
    assert sim.n_balls > 20 and len(sim.balls.blocks) == 2 and np.array_equal(sim.ball_positions(), gathered)
    sim.reset()  # the views stay on MuJoCo's arrays across a reset
    assert np.array_equal(sim.ball_positions(), sim.d.qpos[h.ball_qadr[:, None] + np.arange(3)])


def test_speed_cap_scales_only_the_fast_balls(full_world):
    sim = full_world.sim
    h = sim.h
    sim.reset()
    v = sim.d.qvel
    fast, slow = h.ball_dadr[0], h.ball_dadr[-1]
    v[fast:fast + 3] = (3.0, -4.0, 0.0)  # 5 m/s
    v[slow:slow + 3] = (0.1, 0.0, 0.0)
    sim.balls.cap_speed()
    assert np.allclose(v[fast:fast + 3], np.array([3.0, -4.0, 0.0]) * BALL_SPEED_CAP / 5.0)
    assert np.array_equal(v[slow:slow + 3], (0.1, 0.0, 0.0))
    sim.reset()


def test_wake_near_marks_exactly_the_resting_balls_in_reach(full_world):
    sim = full_world.sim
    h = sim.h
    sim.reset()
    pos = sim.ball_positions()
    p = pos[0]
    r = 0.03
    near = np.einsum("ij,ij->i", pos - p, pos - p) < r * r
    moving = h.ball_dadr[np.flatnonzero(near)[-1]]
    sim.d.qvel[h.ball_dadr] = 0.0
    sim.d.qvel[moving] = 0.2
    sim.wake_balls_near(p, r)
    x = sim.d.qvel[h.ball_dadr]
    woken = (x == 0.0) & np.signbit(x)
    expect = near.copy()
    expect[np.flatnonzero(near)[-1]] = False  # already moving: left as it is
    assert 1 < near.sum() < sim.n_balls and np.array_equal(woken, expect)
    assert sim.d.qvel[moving] == 0.2
    sim.reset()


def test_contacts_of_every_step_are_kept_while_watched(full_world):
    import mujoco

    sim = full_world.sim
    sim.reset()
    sim.watch = False
    sim.step()
    assert sim.d.ncon > 0 and len(sim.contacts()) == 0  # not watched: none kept
    sim.watch = True
    a = sim.h.ball_dadr[0]
    sim.d.qvel[a:a + 3] = (0.0, 0.0, BALL_SPEED_CAP)  # a ball leaves its neighbours during the tick
    per_step = []
    saved = mujoco.mj_step

    def stepping(m, d, *a):
        saved(m, d, *a)
        per_step.append({tuple(int(g) for g in c) for c in d.contact.geom[:d.ncon]})

    mujoco.mj_step = stepping
    try:
        sim.step()
    finally:
        mujoco.mj_step = saved
        sim.watch = False
    got = [tuple(int(g) for g in c) for c in sim.contacts()]
    assert len(per_step) == sim.substeps and per_step[0] != per_step[-1]
    assert got == sorted(set().union(*per_step))
    sim.reset()


def _state(sim):
    d = sim.d
    return b"".join(np.ascontiguousarray(a).tobytes() for a in (d.qpos, d.qvel, d.act, d.qacc_warmstart, d.ctrl))


def test_a_tick_of_plain_steps_is_one_call_of_them_bit_for_bit():
    """A tick with no ramp, no per-step work and no watch runs its physics steps in one MuJoCo
    call: the state after it is that of stepping them one by one."""
    import mujoco

    from quarc.robot.world import MujocoWorld

    worlds = [MujocoWorld(task([bowl("red", 0.42, -0.10, "mung beans", 200)], ["DONE"]), "fast", 64, 36) for _ in range(2)]
    try:
        a, b = (w.sim for w in worlds)
        assert a.balls.per_step is None and not a.watch
        for sim in (a, b):
            sim.d.ctrl[sim.h.arm_act] += 0.05  # something to move towards
        for _ in range(5):
            a.step()
            for _ in range(b.substeps):
                mujoco.mj_step(b.m, b.d)
            b.sim_time += b.substeps * b.m.opt.timestep
            b.balls.after_tick()
        assert _state(a) == _state(b) and a.sim_time == b.sim_time
    finally:
        for w in worlds:
            w.close()


def test_as_slice_keeps_the_elements():
    from quarc.sim.handles import as_slice

    x = np.arange(20.0)
    for idx in ([3, 4, 5, 6], [0], [2, 4, 5], [5, 6, 8], []):
        arr = np.array(idx, dtype=int)
        s = as_slice(arr)
        assert isinstance(s, slice) == (len(idx) > 0 and idx == list(range(idx[0], idx[0] + len(idx))))
        assert np.array_equal(x[s], x[arr])
    assert as_slice(slice(1, 4)) == slice(1, 4)
