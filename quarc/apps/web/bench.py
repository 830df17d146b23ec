"""``quarc bench web``: what watching a run costs.

* ``live``: the live file of a running episode, per step: ``cot-sc-sa`` driven by a zero-latency
  model that replays the reference (as ``quarc bench loop``), symbolic world, one task per
  category, with and without :class:`quarc.eval.live.LiveEpisode` (median of ``repeats``).
* ``pages``: a real run of ``oracle`` and ``reference`` over the built-in suite (symbolic, 300
  episodes) served by the real server on a free loopback port: how long a page and a live poll
  take, the first time and when nothing changed.
"""

from __future__ import annotations

import os
import platform
import statistics
import tempfile
import time
import urllib.request
from pathlib import Path

from quarc.apps.bench_loop import reference_answers
from quarc.apps.web.app import create_app
from quarc.apps.web.server import Server, bind, url_of
from quarc.eval.episode import run_episode
from quarc.eval.live import LiveEpisode
from quarc.eval.results import EpisodeKey
from quarc.eval.runner import EvalConfig, run_eval
from quarc.models.scripted import ScriptedModel
from quarc.planners import create
from quarc.suites import load_tasks
from quarc.tasks.model import TABLE_ORDER
from quarc.world.worlds import make_world


def bench_live(repeats: int = 7) -> dict:
    ts = load_tasks("quarc")
    chosen = [next(t for t in ts.tasks if t.category is c) for c in TABLE_ORDER]
    out = tempfile.mkdtemp(prefix="quarc-bench-web-")

    def once(live: bool) -> tuple[float, int, int]:
        steps = size = 0
        t0 = time.perf_counter()
        for task in chosen:
            planner = create("cot-sc-sa", model=ScriptedModel(reference_answers(task, sequence=True)))
            lv = LiveEpisode(out, EpisodeKey("cot-sc-sa", task.id, 0).id, {"task": task.id}) if live else None
            ep = run_episode(task, planner, make_world("symbolic", task), on_step=lv.step if lv else None)
            if lv is not None:
                size += lv.path.stat().st_size
                lv.close()
            steps += len(ep.steps)
        return (time.perf_counter() - t0) / steps, steps, size

    runs = {False: [], True: []}
    for _ in range(repeats):
        for live in (False, True):
            runs[live].append(once(live))
    off = statistics.median(r[0] for r in runs[False]) * 1000
    on = statistics.median(r[0] for r in runs[True]) * 1000
    steps, size = runs[True][0][1], runs[True][0][2]
    return {"steps": steps, "ms_per_step_without": round(off, 3), "ms_per_step_with": round(on, 3),
            "ms_per_step_added": round(on - off, 3), "bytes_per_step": round(size / steps)}


def bench_pages(polls: int = 10) -> dict:
    root = Path(tempfile.mkdtemp(prefix="quarc-bench-web-"))
    t0 = time.perf_counter()
    run_eval(EvalConfig(tasks="quarc", planners=["oracle", "reference"], sim="symbolic", image_size=None,
                        out=str(root / "run"), progress=False, cache="off"), log=lambda m: None)
    eval_s = time.perf_counter() - t0
    sock = bind("127.0.0.1", 0)
    server = Server(create_app(root), sock).start()
    base = url_of(sock, "")
    out = {"episodes": 300, "eval_s": round(eval_s, 2)}
    try:
        for name, path in (("runs", "/"), ("run", "/runs/run/"), ("poll", "/runs/run/?part=live"),
                           ("episode", "/runs/run/episodes/oracle__obstacles__1__0.html"),
                           ("compare", "/compare?a=run&pa=oracle&b=run&pb=reference")):
            times = []
            for _ in range(polls + 1):
                t = time.perf_counter()
                with urllib.request.urlopen(base + path, timeout=60) as r:
                    r.read()
                times.append(time.perf_counter() - t)
            out[f"{name}_first_ms"] = round(times[0] * 1000, 1)
            out[f"{name}_ms"] = round(statistics.median(times[1:]) * 1000, 1)
    finally:
        server.stop()
    return out


def bench_web(repeats: int = 7, polls: int = 10) -> dict:
    return {"live": bench_live(repeats), "pages": bench_pages(polls),
            "machine": {"cpus": os.cpu_count(), "processor": platform.processor() or platform.machine(),
                        "load_average": [round(x, 2) for x in os.getloadavg()]}}
