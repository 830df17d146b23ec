"""Parity: the reference answers succeed in the MuJoCo world as in the symbolic one, in both
physics modes, and the commands that show the simulation work."""

import json
import os

import pytest

pytest.importorskip("mujoco")

from sim_helpers import run, sample, without_pull  # noqa: E402


def _check(ts, tasks, physics):
    bad = []
    for t in tasks:
        r = run(t, t.answer, physics)
        if not r["success"]:
            bad.append((t.id, r["reasons"]))
    assert bad == []


def test_sample_of_references_succeeds_fast(v1, builtin):
    _check(v1, sample(v1), "fast")
    _check(builtin, sample(builtin), "fast")


@pytest.mark.slow
def test_every_v1_reference_succeeds_fast(v1):
    _check(v1, v1.tasks, "fast")


@pytest.mark.slow
def test_every_builtin_reference_succeeds_fast(builtin):
    _check(builtin, builtin.tasks, "fast")


@pytest.mark.slow  # ~4 min on 2 cores; full physics stays in the default selection through the two tests below
def test_one_reference_per_category_succeeds_full(v1):
    _check(v1, sample(v1, 1), "full")


@pytest.mark.slow  # ~1.5 min
def test_full_physics_second_scoop_far_drop_and_sleeping_ball(builtin):
    """Three mechanisms that failed in full physics until 2026-12-16: the second scoop from a
    pulled bowl of 100 balls (it came up empty), the drop into a tofu bowl 0.767 m out (a ball
    was thrown off the spoon on the way, the hand was out of reach above the bowl), and a ball
    that fell asleep on the tray while the spoon paused above a full bowl and stayed in the air
    when the spoon moved down (``spatial_relationship/13``)."""
    for tid in ("distance/14", "spatial_relationship/14", "spatial_relationship/13"):
        r = run(builtin.get(tid), builtin.get(tid).answer, "full")
        assert r["success"], (tid, r["reasons"])


@pytest.mark.skipif(not os.environ.get("QUARC_SIM_FULL_ALL"), reason="about an hour on 2 cores; set QUARC_SIM_FULL_ALL=1")
def test_every_reference_succeeds_full(v1, builtin):
    _check(v1, v1.tasks, "full")
    _check(builtin, builtin.tasks, "full")


def test_wrong_plans_fail_for_physical_reasons_full(v1):
    far = run(v1.get("distance/1"), without_pull(v1.get("distance/1").answer), "full")
    assert not far["success"] and any("too far" in r for r in far["reasons"])
    door = run(v1.get("obstacles/19"), without_pull(v1.get("obstacles/19").answer), "full")
    assert not door["success"] and any("dumbwaiter door hit it" in r for r in door["reasons"])


def test_fast_and_full_give_the_same_verdicts(v1):
    for tid in ("obstacles/1", "amount_ambiguity/1"):
        t = v1.get(tid)
        for plan in ([*t.answer], without_pull(t.answer) if "pull_bowl_closer" in t.answer else ["grasp_spoon", "DONE"]):
            a, b = run(t, plan, "fast"), run(t, plan, "full")
            assert a["success"] == b["success"], (tid, plan, a["reasons"], b["reasons"])


def test_render_command(tmp_path, v1_path, capsys):
    from PIL import Image

    from quarc.apps.cli import main

    out = tmp_path / "scene.png"
    assert main(["render", "--tasks", str(v1_path), "--task", "obstacles/19", "--out", str(out),
                 "--width", "480", "--height", "270", "--steps", "2", "--video", str(tmp_path / "v.mp4")]) == 0
    im = Image.open(out)
    assert im.size == (480, 270)
    assert (tmp_path / "v.mp4").stat().st_size > 1000
    err = capsys.readouterr().err
    assert "move_to_green_bowl" in err and "pull_bowl_closer" in err


def test_bench_sim_command(tmp_path):
    from quarc.apps.cli import main

    out = tmp_path / "b.json"
    assert main(["bench", "sim", "--json", str(out), "--modes", "fast", "--frames", "2"]) == 0
    d = json.loads(out.read_text())
    f = d["fast"]
    assert set(f) >= {"real_time_factor", "ms_per_skill", "ms_per_frame_1080p", "ms_per_frame_540p"}
    assert f["real_time_factor"] > 1 and f["reference_successes"] == f["tasks"] == 5
    assert d["machine"]["nproc"] >= 1


def test_bench_sim_every_reference_with_frames_on_two_workers(tmp_path, builtin, capsys):
    """``--all-references`` replays every reference of a source with a frame of the asked size
    before every step, split over worker processes; bad sizes and worker counts are errors."""
    from quarc.apps.cli import main
    from quarc.tasks.sources import dump_suite

    tasks = sorted(builtin.tasks, key=lambda t: len(t.answer))[:3]
    suite = tmp_path / "tiny.json"
    suite.write_text(dump_suite(tasks, "tiny"), "utf-8")
    out = tmp_path / "b.json"
    assert main(["bench", "sim", "--json", str(out), "--modes", "fast", "--frames", "1", "--tasks", str(suite),
                 "--all-references", str(suite), "--frame-size", "320x180", "--workers", "2"]) == 0
    a = json.loads(out.read_text())["fast"]["all_references"]
    steps = sum(len([s for s in t.answer if s != "DONE"]) + 1 for t in tasks)  # each plan and its DONE
    assert a["tasks"] == a["reference_successes"] == 3 and a["workers"] == 2 and a["frame_size"] == [320, 180]
    assert a["steps"] == steps and a["frames"] == steps + 3  # one before every step, and the final scene
    for bad in (["--frame-size", "320"], ["--frame-size", "4000x2000"], ["--workers", "0"]):
        with pytest.raises(SystemExit):
            main(["bench", "sim", "--json", str(out), "--all-references", str(suite), *bad])
    assert "WIDTHxHEIGHT" in capsys.readouterr().err
