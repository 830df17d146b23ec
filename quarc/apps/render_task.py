"""``quarc render``: one task's scene as a PNG (initial, or after some skills), and a video."""

from __future__ import annotations

from pathlib import Path

from PIL import Image

from quarc.errors import QuarcError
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
    try:
        if video:
            Path(video).parent.mkdir(parents=True, exist_ok=True)
            world.record_video(video, size=video_size)
        for s in skills:
            o = world.execute(s)
            log.append(f"{s}: {o.effect}")
        rgb = world.render(width, height)
        vid = world.stop_video()
    finally:
        world.close()
    p = Path(out)
    if p.parent and not p.parent.exists():
        p.parent.mkdir(parents=True, exist_ok=True)
    try:
        Image.fromarray(rgb).save(p)
    except (OSError, ValueError) as e:
        raise QuarcError(f"cannot write {p}: {e}") from e
    return {"image": str(p), "video": vid, "log": log, "steps": len(skills)}
