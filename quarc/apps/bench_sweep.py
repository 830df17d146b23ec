"""``quarc bench sweep``: is a sweep against an API model bounded by the model or by the harness?

A loopback server (:mod:`quarc.apps.reference_server`, its own process) answers every prompt with
the reference plan after ``latency_s``; ``quarc eval`` runs a planner (``cot-sc-sa``) on the
suite against it with ``in_flight = workers x concurrency`` episodes at once. Printed and
written:

- ``episodes_per_minute``: what the run achieved, wall clock from the start of the run to its last
  row (the report made after it is left out);
- ``model_bound_episodes_per_minute``: what the calls' latency alone allows at that
  concurrency: the episodes' model calls (``model_calls x latency_s`` each, nothing else) laid
  out on ``in_flight`` slots in the run's order, as the scheduler does; ``N / that makespan``
  (the tail of a finite run, with fewer episodes than slots left, is in both);
- ``ratio`` of the two; ``mb_per_episode``: the process's peak resident memory over what it
  held before the run, per episode in flight (every worker process counted);
- ``cpu_s_per_episode``: CPU seconds of the run's processes and the server per episode, and
  ``cpu_bound_episodes_per_minute``: what the machine's cores allow at that cost (the harness's
  own bound; on a machine shared with other jobs the measured rate falls below both).
"""

from __future__ import annotations

import heapq
import os
import selectors
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from quarc.errors import QuarcError
from quarc.eval.results import read_results
from quarc.eval.runner import EvalConfig, run_eval
from quarc.apps.bench_model import machine
from quarc.apps.reference_server import MODEL_NAME
from quarc.world.worlds import takes_setting


def _rss_mb(pid: int | None = None) -> float:
    try:
        for line in open(f"/proc/{pid or 'self'}/status", encoding="ascii"):
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    except OSError:
        pass
    return 0.0


class _MemoryWatch:
    """The peak of the resident memory of this process and its children, sampled every 0.2 s."""

    def __init__(self):
        self.peak = self.base = self._now()
        self._stop = threading.Event()
        self._t = threading.Thread(target=self._run, daemon=True)

    @staticmethod
    def _now() -> float:
        me = os.getpid()
        total = _rss_mb()
        try:
            kids = Path(f"/proc/{me}/task/{me}/children").read_text().split()
        except OSError:
            kids = []
        return total + sum(_rss_mb(int(k)) for k in kids)

    def _run(self) -> None:
        while not self._stop.wait(0.2):
            self.peak = max(self.peak, self._now())

    def __enter__(self):
        self._t.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._t.join()


def _cpu_s() -> float:
    """CPU seconds of this process and of its children that have ended."""
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


#: Seconds the reference server may take to say that it listens (it reads the suite first).
START_TIMEOUT_S = 60.0


def first_line(stream, timeout_s: float) -> str:
    """The first line of the pipe ``stream`` (bytes), or what came of it by ``timeout_s`` s: a
    child that prints slowly, or never, holds no one past the deadline."""
    end = time.monotonic() + timeout_s
    fd = stream.fileno()
    buf = b""
    with selectors.DefaultSelector() as sel:
        sel.register(fd, selectors.EVENT_READ)
        while b"\n" not in buf:
            left = end - time.monotonic()
            if left <= 0 or not sel.select(left):
                break
            chunk = os.read(fd, 4096)
            if not chunk:
                break
            buf += chunk
    return buf.split(b"\n", 1)[0].decode("utf-8", "replace")


def start_server(latency_s: float, tasks: str, timeout_s: float = START_TIMEOUT_S) -> tuple[subprocess.Popen, str]:
    """The reference server in a process of its own; its URL once it listens (within ``timeout_s``)."""
    p = subprocess.Popen([sys.executable, "-m", "quarc.apps.reference_server", "--latency", str(latency_s),
                          "--tasks", tasks], stdout=subprocess.PIPE)
    line = first_line(p.stdout, timeout_s)
    if not line.startswith("listening on "):
        p.kill()
        p.wait(timeout=10)
        raise QuarcError(f"the reference server did not start within {timeout_s:g} s (said {line.strip()!r}, "
                         f"exit {p.poll()})")
    return p, line.split("listening on ", 1)[1].strip()


def model_bound_makespan(calls: list[int], latency_s: float, slots: int) -> float:
    """The wall time of episodes that cost only ``calls[i] x latency_s`` each, started in order on
    ``slots`` slots as each frees up."""
    free = [0.0] * max(1, slots)
    end = 0.0
    for c in calls:
        t = heapq.heappop(free) + c * latency_s
        end = max(end, t)
        heapq.heappush(free, t)
    return end


def bench_sweep(latency_s: float = 2.0, concurrency: int = 32, workers: int = 1, planner: str = "cot-sc-sa",
                tasks: str = "quarc", limit: int | None = None, sim: str = "mujoco", physics: str = "fast",
                image_size=(960, 540), out: str | None = None, log=print) -> dict:
    server, url = start_server(latency_s, tasks)
    tmp = None
    try:
        if out is None:
            tmp = tempfile.TemporaryDirectory(prefix="quarc-sweep-")
            out = str(Path(tmp.name) / "run")
        cfg = EvalConfig(tasks=tasks, planners=[planner], model=MODEL_NAME, base_url=url,
                         model_options={"vision": True, "max_retries": 0}, limit=limit, workers=workers,
                         concurrency=concurrency, sim=sim, physics=physics, image_size=image_size, cache="off",
                         out=out, progress=False, stop_after_unreachable=0)
        cpu0 = _cpu_s()
        with _MemoryWatch() as mem:
            t0 = time.time()
            summary = run_eval(cfg, log=lambda m: None)
            # to the last row written (the report made after it is not the sweep's)
            wall = (Path(out) / "results.jsonl").stat().st_mtime - t0
        load = os.getloadavg()
        rows = list(read_results(Path(out) / "results.jsonl"))
    finally:
        server.terminate()
        try:
            server.wait(timeout=10)
        except subprocess.TimeoutExpired:
            server.kill()
        if tmp is not None:
            tmp.cleanup()
    cpu = _cpu_s() - cpu0  # the run's processes and the server's, waited for above
    errors = [r for r in rows if r.get("error")]
    if errors:
        raise QuarcError(f"{len(errors)} episode(s) of the sweep ended in errors (the first: {errors[0]['error']})")
    n = len(rows)
    in_flight = workers * concurrency
    calls = [int(r["model_calls"]) for r in rows]
    bound = n / model_bound_makespan(calls, latency_s, in_flight) * 60 if n else 0.0
    rate = n / wall * 60 if wall > 0 else 0.0
    return {
        "episodes_per_minute": round(rate, 2), "model_bound_episodes_per_minute": round(bound, 2),
        "ratio": round(rate / bound, 3) if bound else None, "in_flight": in_flight, "latency_s": latency_s,
        "episodes": n, "mb_per_episode": round(max(0.0, mem.peak - mem.base) / max(1, min(in_flight, n)), 1),
        "workers": workers, "concurrency": concurrency, "wall_s": round(wall, 2),
        "successes": sum(1 for r in rows if r["success"]), "model_calls": sum(calls),
        "mean_calls_per_episode": round(sum(calls) / max(1, n), 2), "peak_rss_mb": round(mem.peak, 1),
        "rss_before_mb": round(mem.base, 1), "planner": planner, "sim": sim, "physics": physics if takes_setting(sim, "physics") else None,
        "image_size": list(image_size) if image_size else None, "tasks": tasks, "limit_per_category": limit,
        "load_average_after": [round(x, 2) for x in load], "machine": machine(),
        "not_run": summary.get("not_run", 0), "cpu_s_per_episode": round(cpu / max(1, n), 2),
        "cpu_bound_episodes_per_minute": round((os.cpu_count() or 1) * 60 * n / cpu, 2) if cpu > 0 else None,
    }
