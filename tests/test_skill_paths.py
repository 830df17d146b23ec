"""The skills' paths as plain data (no physics): where the tray goes once it holds food."""

import math

import pytest

from quarc.sim.config import DEFAULT_CONFIG as cfg
from quarc.sim.frames import add, rotate, slerp
from quarc.skills import scoop
from quarc.skills.path import hand_pose, spoon_of_hand

AFTER_SETTLE = ("lift", "carry", "retreat")
BOWLS = [(0.45, 0.0), (0.55, -0.2), (0.62, 0.25), (0.66, -0.05)]


def _poses(path):
    return {w.label: w.pose for w in path.waypoints}


def _edge(pose, end):
    """The bottom edge of the tray's back wall (``end`` -1) or of its open tip (+1)."""
    sp = cfg.spoon
    return add(pose.pos, rotate(pose.quat, (end * sp.tray_length / 2, 0.0, -sp.thickness)))


def _back_edge(pose):
    return _edge(pose, -1)


TRAY_OFFSET = (cfg.spoon.tray_x, 0.0, -cfg.spoon.tray_z)


def _tray_of_hand(p, q):
    """The inverse of :func:`hand_pose`: where the tray is when the hand is at (p, q)."""
    p_spoon, q_spoon = spoon_of_hand(p, q, cfg.grip_depth)
    return add(p_spoon, rotate(q_spoon, TRAY_OFFSET)), q_spoon


FLOOR = cfg.table_top + cfg.bowl.base + cfg.bowl.wall_lift + scoop.CLEARANCE


@pytest.mark.parametrize("xy", BOWLS)
def test_a_loaded_tray_only_rises_after_the_scoop(xy):
    """From the settle on, the tray never goes down, and the carry pose stays at the lifted
    height: until 2026-12-18 it rose another 7.5 cm above the bowl (the lift's height counted
    twice) and came back down for the retreat, which threw whole spoonfuls of large balls off in
    full physics."""
    p = _poses(scoop.path(cfg, *xy, "red"))
    z = [p["settle"].pos[2]] + [p[k].pos[2] for k in AFTER_SETTLE]
    assert all(b >= a - 1e-9 for a, b in zip(z, z[1:])), z
    above = cfg.table_top + cfg.bowl.height + 0.03
    assert p["lift"].pos[2] == pytest.approx(above)
    assert abs(p["carry"].pos[2] - above) < 0.01
    assert p["retreat"].pos[2] == max(z)


@pytest.mark.parametrize("xy", BOWLS)
def test_the_carry_tilt_turns_about_the_back_edge(xy, monkeypatch):
    """If the carrying tilt differs from the scooping one, the tray turns from the lifted pose
    about the bottom of its back wall, which stays where it is."""
    monkeypatch.setattr(scoop, "CARRY_TILT", math.radians(-25.0))
    p = _poses(scoop.path(cfg, *xy, "red"))
    a, b = _back_edge(p["lift"]), _back_edge(p["carry"])
    assert math.dist(a, b) < 1e-9
    assert p["carry"].quat != pytest.approx(p["lift"].quat)
    # ... and tipping further raises the tip, not the tray: its centre moves by under 1 cm
    assert math.dist(p["carry"].pos, p["lift"].pos) < 0.01


@pytest.mark.parametrize("xy", BOWLS)
def test_the_tray_sweeps_tip_down_and_never_below_its_tip(xy):
    """Dip and sweep: the tip's bottom edge as low as a level tray's underside at the scoop's
    clearance, the back raised (a wedge the balls ride up onto). Between the waypoints, as the
    executor moves the hand (position linear, orientation slerped), the tray stays at least half
    a millimetre off the bowl's floor, the tilt included (from a level sweep the tilt's arc took
    the back edge 0.3 mm into the floor)."""
    from types import SimpleNamespace

    path = scoop.path(cfg, *xy, "red")
    p = _poses(path)
    for k in ("dip", "sweep"):
        tip, back = _edge(p[k], 1), _edge(p[k], -1)
        assert tip[2] == pytest.approx(FLOOR - cfg.spoon.thickness, abs=1e-9)
        rise = back[2] - tip[2]
        assert rise == pytest.approx(cfg.spoon.tray_length * math.sin(scoop.SWEEP_PITCH), rel=1e-6) and rise > 0.004
    hands = [hand_pose(w, cfg.grip_depth, TRAY_OFFSET) for w in path.waypoints]
    labels = [w.label for w in path.waypoints]
    lowest = FLOOR - scoop.CLEARANCE + 0.0005  # the bowl floor's top and half a millimetre
    for i in range(labels.index("dip"), labels.index("lift") + 1):
        a, b = hands[i - 1], hands[i]
        for j in range(41):
            s = j / 40
            hp = tuple(x + (y - x) * s for x, y in zip(a.pos, b.pos))
            tp, tq = _tray_of_hand(hp, slerp(a.quat, b.quat, s))
            pose = SimpleNamespace(pos=tp, quat=tq)
            assert min(_edge(pose, 1)[2], _edge(pose, -1)[2]) >= lowest, (labels[i], s)
