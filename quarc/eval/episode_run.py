"""The episode call: one episode of a run, closed loop, from its key to its result row.

:func:`run_one` takes a worker (:class:`~quarc.eval.worker.Worker`: the run's configuration, model
and tasks) and an episode key; it builds the planner and the world, runs the episode
(:func:`quarc.eval.episode.run_episode`), writes its trace, images and video into the run folder,
and returns its row. Whatever goes wrong around the episode becomes an error row.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

from quarc.eval.episode import run_episode
from quarc.eval.live import LiveEpisode
from quarc.eval.results import EpisodeKey, file_id, write_json_atomic
from quarc.eval.robustness import robustness, robustness_fields
from quarc.eval.rows import episode_row, error_row
from quarc.eval.runconfig import EvalConfig
from quarc.eval.selection import model_name
from quarc.files import write_atomic, write_content_addressed
from quarc.planners.prompts import prompt_hash


def run_one(worker, key: EpisodeKey, desk=None) -> dict:
    """Run one episode of ``worker``'s run (a :class:`~quarc.eval.worker.Worker`) and write its
    trace; returns the result row. Runs in a worker.

    Whatever goes wrong around the episode (a model server that cannot be reached, a world that
    cannot be built) becomes a failed row with the error, so that the run goes on.
    """
    try:
        return _run_one(worker, key, desk)
    except Exception as e:  # noqa: BLE001 - recorded, not raised
        planner_name, task_id, seed = EpisodeKey(*key)
        return error_row(planner_name, task_id, seed, model_name(worker.cfg, planner_name), e)


def _run_one(worker, key: EpisodeKey, desk=None) -> dict:
    cfg = worker.cfg
    planner_name, task_id, seed = key = EpisodeKey(*key)
    eid = key.id
    out = Path(cfg.out)
    task = worker.task(seed, task_id)
    t0 = time.perf_counter()
    world = planner = video = video_part = None
    live = LiveEpisode(out, eid, {"task": task.id, "category": task.category.title, "planner": planner_name,
                                  "seed": seed, "instruction": task.instruction, "objects": task.object_list()})
    ran = False
    try:
        planner, model = worker.planner(planner_name, desk)
        world = worker.world(task)
        img_dir = out / "images" / file_id(eid)

        def sink(step: int, png: bytes) -> str:
            p = write_atomic(img_dir / f"step_{step:02d}.png", png)
            return str(p.relative_to(out))

        video = video_part = None
        if cfg.video and world.records_video:
            video = out / "videos" / f"{file_id(eid)}.mp4"
            video_part = video.with_name(f".{video.stem}.part.mp4")  # the video once it is whole
            video.parent.mkdir(parents=True, exist_ok=True)
            world.record_video(str(video_part), size=(640, 360))
        ep = run_episode(task, planner, world, extra_steps=cfg.extra_steps,
                         image_size=tuple(cfg.image_size) if cfg.image_size else None, image_sink=sink,
                         on_step=live.step, **robustness(cfg, task, seed))
        if video is not None:
            world.stop_video()
            if video_part.exists():
                os.replace(video_part, video)
        ran = True
    finally:
        if world is not None:
            world.close()
        if video_part is not None:
            video_part.unlink(missing_ok=True)
        live.close(remove=not ran)  # an episode that could not run leaves only its error row
    row = _row_and_trace(cfg, ep, eid, seed, out, time.perf_counter() - t0, video, getattr(planner, "system", None),
                         cfg.model if model is not None else None)
    live.close()  # the trace now holds the steps
    return row


def _row_and_trace(cfg: EvalConfig, ep, eid: str, seed: int, out: Path, wall: float, video, system,
                   model_name: str | None = None) -> dict:
    trace_rel = f"traces/{file_id(eid)}.json"
    trace = {
        "episode": eid, "task": ep.task.id, "category": ep.task.category.title, "instruction": ep.task.instruction,
        "objects": ep.task.object_list(), "reference": list(ep.task.answer), "planner": ep.planner, "model": model_name,
        "seed": seed, "verdict": ep.verdict.to_dict(), "done": ep.done, "error": ep.error, "error_trace": ep.error_trace,
        "steps": [s.to_dict() for s in ep.steps], "final_image": ep.final_image,
        "video": str(Path(video).relative_to(out)) if video and Path(video).exists() else None,
        **robustness_fields(cfg, ep),
        **ep.reachability,
    }
    if system:  # stored once per hash (and written again when a failed write cut it); each call names its hash
        p = out / "prompts" / f"{prompt_hash(system)}.txt"
        write_content_addressed(p, system)
        trace["system_prompt"] = str(p.relative_to(out))
    write_json_atomic(out / trace_rel, trace)
    return episode_row(ep, model_name, seed, wall, trace_rel, {**robustness_fields(cfg, ep), **ep.reachability})
