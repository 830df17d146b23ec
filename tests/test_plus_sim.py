"""The compositional tier in MuJoCo: every reference of ``quarc-plus`` succeeds in fast physics
(slow: about 10 minutes on 2 idle cores; ``quarc replay --tasks quarc-plus --sim mujoco`` is the
same check from the command line) and in full physics (``QUARC_SIM_FULL_ALL=1``), the scoops
that failed in full physics until 2026-12-18 hold their food, and the typical mistake of a far
source fails physically."""

import os

import pytest

pytest.importorskip("mujoco")

from sim_helpers import run, without_pull  # noqa: E402

from quarc.suites import load_tasks  # noqa: E402


@pytest.fixture(scope="module")
def plus():
    return load_tasks("quarc-plus")


@pytest.mark.slow
def test_every_plus_reference_succeeds_fast(plus):
    bad = [(t.id, r["reasons"]) for t in plus.tasks for r in [run(t, t.answer, "fast")] if not r["success"]]
    assert bad == []


@pytest.mark.slow
def test_a_far_source_scooped_without_pulling_fails_in_mujoco(plus):
    t = next(t for t in plus.tasks if t.constraints == ("reach", "multi"))
    assert run(t, t.answer, "fast")["success"]
    assert not run(t, without_pull(t.answer), "fast")["success"]


def test_a_spoonful_of_large_balls_stays_on_the_spoon_in_full_physics(plus):
    """The first scoop of ``amount_ambiguity/9`` (bubble, the largest balls, from a full bowl) in
    full physics: the load the tray lifts out of the bowl is still on it when the scoop ends, and
    nothing lies on the table. Until 2026-12-18 the carry pose rose 7.5 cm above the bowl and the
    retreat came back down: the whole spoonful left the tray, four balls on the table."""
    from quarc.robot.world import MujocoWorld

    t = plus.get("amount_ambiguity/9")
    prefix = list(t.answer[: t.answer.index("scoop") + 1])
    w = MujocoWorld(t, "full", 320, 180)
    try:
        for s in prefix:
            w.execute(s)
        st = w.state
    finally:
        w.close()
    assert not st.spills, st.spills
    assert st.load is not None and st.load.topping == "bubble" and st.load.balls >= 6, st.load


@pytest.mark.slow  # about 20 s of CPU
def test_a_second_scoop_through_the_first_ones_trench_holds_food_in_full_physics(plus):
    """``distance/27`` scoops twice from the pulled purple bowl. With a level tray the second
    sweep ran through the first one's trench and only pushed balls ahead of its tip, which fell
    back as the tip rose: the spoon came up empty. The tray sweeps tip down now (a wedge)."""
    t = plus.get("distance/27")
    r = run(t, t.answer, "full")
    assert r["success"], r["reasons"]


@pytest.mark.skipif(not os.environ.get("QUARC_SIM_FULL_ALL"), reason="about 40 minutes on 2 cores; set QUARC_SIM_FULL_ALL=1")
def test_every_plus_reference_succeeds_full(plus):
    bad = [(t.id, r["reasons"]) for t in plus.tasks for r in [run(t, t.answer, "full")] if not r["success"]]
    assert bad == []
