"""``quarc bench loop``: the harness's CPU time per episode and per step, split by part."""

from __future__ import annotations

import pytest

from quarc.apps.bench_loop import bench_loop


def test_the_cpu_of_a_rendered_episode_is_split_into_frame_png_skill_and_the_rest():
    pytest.importorskip("mujoco")
    r = bench_loop(sim="mujoco", physics="fast", image_size=(320, 180), episodes=1)
    parts = [r[f"cpu_ms_per_step_{k}"] for k in ("frame", "png", "skill", "rest")]
    assert r["cpu_ms_per_step_frame"] > 0 and r["cpu_ms_per_step_png"] > 0 and r["cpu_ms_per_step_skill"] > 0
    assert sum(parts) == pytest.approx(r["cpu_ms_per_step"], abs=0.05)
    assert r["cpu_s_per_episode"] * 1000 == pytest.approx(r["cpu_ms_per_step"] * r["steps"], rel=0.01)
    assert len(r["load_average_after"]) == 3


def test_a_world_without_images_spends_nothing_on_frames_or_pngs():
    r = bench_loop(sim="symbolic", image_size=None, episodes=2)
    assert r["cpu_ms_per_step_frame"] == r["cpu_ms_per_step_png"] == 0
    assert r["cpu_s_per_episode"] > 0 and r["cpu_ms_per_step_rest"] > 0
