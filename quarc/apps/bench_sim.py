"""``quarc bench sim``: how fast the simulation runs, per physics mode.

For each mode, the reference answers of ``per_category`` tasks of each category are executed in a
:class:`~quarc.robot.world.MujocoWorld` (default: the first task of each category of the built-in
suite), and then frames of the final scene are rendered at 1920x1080 and at 960x540:

- ``real_time_factor``: simulated seconds per wall second over the executed skills (IK, physics,
  reading the state; everything ``execute`` does);
- ``ms_per_skill``: wall milliseconds per executed skill;
- ``ms_per_frame_1080p`` / ``ms_per_frame_540p``: wall milliseconds per rendered frame (the
  first frame of each size, which creates the GL context, is reported apart);

with the number of tasks, skills and balls, the reference successes, the scene build time and a
description of the machine.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import platform
import time
from concurrent.futures import ProcessPoolExecutor

import mujoco

from quarc.eval.episode import run_episode
from quarc.planners.scripted import ScriptedPlanner
from quarc.robot.world import MujocoWorld
from quarc.suites import load_tasks
from quarc.tasks.model import TABLE_ORDER
from quarc.tasks.skills import DONE


def machine() -> dict:
    cpu = ""
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            for line in f:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass

    return {"nproc": os.cpu_count(), "cpu": cpu, "python": platform.python_version(), "mujoco": mujoco.__version__,
            "MUJOCO_GL": os.environ.get("MUJOCO_GL", ""), "gl_renderer": _gl_renderer()}


def _gl_renderer() -> str:
    try:
        from OpenGL import GL  # optional (PyOpenGL): only to name the GL renderer

        r = GL.glGetString(GL.GL_RENDERER)
        return r.decode() if r else ""
    except Exception:  # no current context, or PyOpenGL missing
        return ""


def _frames(world, width: int, height: int, n: int) -> tuple[float, float]:
    t0 = time.perf_counter()
    world.render(width, height)
    first = time.perf_counter() - t0
    t0 = time.perf_counter()
    for _ in range(n):
        world.render(width, height)
    return first * 1000, (time.perf_counter() - t0) * 1000 / max(1, n)


def bench_mode(tasks, physics: str, frames: int = 10, log=None) -> dict:
    sim_s = wall_s = 0.0
    skills = ok = warnings = 0
    balls = []
    build = []
    f1080 = f540 = first1080 = first540 = 0.0
    gl = ""
    for i, t in enumerate(tasks):
        t0 = time.perf_counter()
        w = MujocoWorld(t, physics=physics)
        build.append(time.perf_counter() - t0)
        plan = [s for s in t.answer if s != DONE]
        ep = run_episode(t, ScriptedPlanner(plan), w, step_limit=len(plan) + 1)
        ok += ep.verdict.success
        sim_s += w.stats["sim_s"]
        wall_s += w.stats["wall_s"]
        skills += w.stats["skills"]
        balls.append(w.sim.n_balls)
        warnings += w.stats["mujoco_warnings"]
        if i == 0:
            first1080, f1080 = _frames(w, 1920, 1080, frames)
            first540, f540 = _frames(w, 960, 540, frames)
            gl = _gl_renderer()
        w.close()
        if log:
            log(f"  {physics}: {t.id}: {'ok' if ep.verdict.success else 'FAILED'} ({w.stats['skills']} skills, "
                f"{w.stats['sim_s']:.1f} s simulated in {w.stats['wall_s']:.1f} s)")
    return {
        "real_time_factor": round(sim_s / wall_s, 3) if wall_s else None,
        "ms_per_skill": round(1000 * wall_s / max(1, skills), 1),
        "ms_per_frame_1080p": round(f1080, 1),
        "ms_per_frame_540p": round(f540, 1),
        "ms_first_frame_1080p": round(first1080, 1),
        "ms_first_frame_540p": round(first540, 1),
        "tasks": len(tasks), "skills": skills, "reference_successes": ok,
        "simulated_s": round(sim_s, 2), "wall_s": round(wall_s, 2),
        "balls_mean": round(sum(balls) / max(1, len(balls)), 1),
        "ms_scene_build": round(1000 * sum(build) / max(1, len(build)), 1),
        "mujoco_warnings": warnings,
        "gl_renderer": gl,
    }


def _replay_chunk(source, ids, physics, image_size) -> dict:
    """Worker of :func:`replay_all`: the reference answers of the tasks ``ids`` of ``source``."""
    ts = load_tasks(source)
    ok = steps = frames = 0
    sim_s = 0.0
    failed = []
    for tid in ids:
        t = ts.get(tid)
        w = MujocoWorld(t, physics)
        count = {"n": 0}
        render = w.render

        def counted(width=None, height=None, _r=render, _c=count):
            _c["n"] += 1
            return _r(width, height)

        w.render = counted
        plan = [s for s in t.answer if s != DONE]
        ep = run_episode(t, ScriptedPlanner(plan), w, step_limit=len(plan) + 1, image_size=image_size)
        ok += ep.verdict.success
        if not ep.verdict.success:
            failed.append((t.id, list(ep.verdict.reasons)))
        steps += len(ep.steps)
        frames += count["n"]
        sim_s += w.stats["sim_s"]
        w.close()
    return {"ok": ok, "steps": steps, "frames": frames, "sim_s": sim_s, "failed": failed}


def replay_all(source, physics: str = "fast", image_size=(960, 540), log=None, workers: int = 1) -> dict:
    """Every reference answer of the tasks of ``source``, closed loop, with one ``image_size``
    frame rendered (and PNG-encoded) before every step, as a planner that looks at the scene
    would need: total wall time, on ``workers`` processes (each with its own scenes and GL
    context; process start-up is part of the time)."""
    t0 = time.perf_counter()
    ids = [t.id for t in load_tasks(source).tasks]
    workers = max(1, min(int(workers), len(ids) or 1))
    chunks = [ids[k::workers] for k in range(workers)]
    if workers == 1:
        parts = [_replay_chunk(source, ids, physics, image_size)]
    else:
        with ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn")) as pool:
            parts = list(pool.map(_replay_chunk, [source] * workers, chunks, [physics] * workers,
                                  [image_size] * workers))
    wall = time.perf_counter() - t0
    failed = [f for p in parts for f in p["failed"]]
    if log:
        for tid, reasons in failed:
            log(f"  {tid}: FAILED {reasons}")
    steps = sum(p["steps"] for p in parts)
    return {"tasks": len(ids), "reference_successes": sum(p["ok"] for p in parts), "failed": [f[0] for f in failed],
            "steps": steps, "frames": sum(p["frames"] for p in parts), "frame_size": list(image_size),
            "workers": workers, "wall_s": round(wall, 1), "simulated_s": round(sum(p["sim_s"] for p in parts), 1),
            "ms_per_step": round(1000 * wall / max(1, steps), 1)}


def bench_sim(tasks="quarc", per_category: int = 1, frames: int = 10, modes=("fast", "full"), log=None,
              all_references=None, frame_size=(960, 540), workers: int = 1) -> dict:
    ts = load_tasks(tasks)
    chosen = []
    for cat in TABLE_ORDER:
        chosen += [t for t in ts.tasks if t.category == cat][:per_category]
    out = {}
    for mode in modes:
        if log:
            log(f"bench sim: {mode} mode, {len(chosen)} tasks")
        out[mode] = bench_mode(chosen, mode, frames, log)
    if all_references:
        if log:
            log(f"bench sim: every reference of {all_references} in fast mode with a {frame_size[0]}x{frame_size[1]} "
                f"frame per step, {workers} worker(s)")
        block = out.setdefault("fast", {})
        block["all_references"] = replay_all(all_references, "fast", tuple(frame_size), log, workers)
        block["all_references"]["source"] = str(all_references)
    out["machine"] = machine()
    out["machine"]["gl_renderer"] = next((out[m]["gl_renderer"] for m in modes if out[m]["gl_renderer"]), "")
    out["task_source"] = ts.source
    return out
