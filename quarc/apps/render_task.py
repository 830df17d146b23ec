"""``quarc render``: one task's scene as a PNG (initial, or after some skills), and a video."""

from __future__ import annotations

import io
import os
from pathlib import Path

from PIL import Image

from quarc.errors import QuarcError
from quarc.files import write_atomic
from quarc.eval.replay import normalise_plan
from quarc.robot.world import MujocoWorld
from quarc.suites import load_tasks
from quarc.tasks.skills import DONE


def render_task(tasks, task_id: str, out, plan=None, steps: int | None = None, width: int = 1920,
                height: int = 1080, physics: str = "fast", video=None, seed: int = 0,
                video_size: tuple[int, int] = (960, 540)) -> dict:
    """Build ``task_id``'s scene, execute ``plan`` (or the first ``steps`` of the reference
    answer), save the camera image to ``out``; with ``video`` record the execution as mp4."""
    task = load_tasks(tasks, seed=seed).get(task_id)
    if plan is None:
        plan = list(task.answer[:steps]) if steps else []
    skills, notes = normalise_plan(plan, task.colors) if plan else ([], [])
    skills = [s for s in skills if s != DONE]
    world = MujocoWorld(task, physics=physics, width=max(width, 16), height=max(height, 16))
    log = [f"note: {n}" for n in notes if "DONE" not in n]
    part = Path(video).with_name(f".{Path(video).stem}.part.mp4") if video else None  # the video once whole
    vid = None
    try:
        if video:
            Path(video).parent.mkdir(parents=True, exist_ok=True)
            world.record_video(str(part), size=video_size)
        for s in skills:
            o = world.execute(s)
            log.append(f"{s}: {o.effect}")
        rgb = world.render(width, height)
        if world.stop_video():
            os.replace(part, video)
            vid = str(video)
    finally:
        world.close()
        if part is not None:
            part.unlink(missing_ok=True)
    p = Path(out)
    try:
        fmt = Image.registered_extensions().get(p.suffix.lower())
        if fmt is None:
            raise ValueError(f"unknown file extension: {p.suffix or '(none)'}")
        buf = io.BytesIO()
        Image.fromarray(rgb).save(buf, format=fmt)
        write_atomic(p, buf.getvalue())  # whole or not at all
    except (OSError, ValueError) as e:
        raise QuarcError(f"cannot write {p}: {e}") from e
    return {"image": str(p), "video": vid, "log": log, "steps": len(skills)}
