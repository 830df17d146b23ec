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
  held before the run, per episode in flight (every worker process counted; it shares out the
  process's fixed cost too: with several levels, ``mb_per_added_episode`` is the growth of the
  peak from the level before per episode added, what one more episode in flight costs);
- ``cpu_s_per_episode``: CPU seconds of the run's processes and the server per episode, and
  ``cpu_bound_episodes_per_minute``: what the machine's cores allow at that cost (the harness's
  own bound; on a machine shared with other jobs the measured rate falls below both), and
  ``ratio_to_lower_bound``: the rate over the lower of the two bounds; ``cores_used``: the run's
  CPU seconds over its wall time (below ``cores`` while it waits, or gets less than the machine:
  ``cores_used x 60 / cpu_s_per_episode`` is the rate the CPU it got allows);
- ``call_latency_s_mean``: the time a model call took as the planner saw it (the server's
  ``latency_s`` plus the client's and the event loop's share), and ``harness_s_per_episode``: an
  episode's wall time minus its calls' (scene, skills, images, prompts, and the waits for a
  core or the GIL among them): where an episode's time goes besides the model.

:func:`bench_sweep_levels` runs one sweep per level of ``concurrency`` (``--concurrency
32,64,128,256``), each in a fresh process (so that one level's memory is not the next one's),
and stops a level whose resident memory passes ``max_rss_mb`` (or would, by the MB per episode
of the level before it): such a level is reported as stopped, with why, and no higher one runs.
"""

from __future__ import annotations

import contextlib
import heapq
import json
import multiprocessing as mp
import os
import signal
import selectors
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from quarc.errors import QuarcError
from quarc.eval.pool import MODE_ENV, SIZE_ENV
from quarc.gate import SLOTS_ENV
from quarc.eval.results import read_results
from quarc.eval.runner import EvalConfig, check_environment, run_eval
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
    """The peak of the resident memory of this process and every process below it (worker
    processes, a pool's simulator processes, the server), sampled every 0.2 s. Which processes
    those are is looked up once a second: that walks every thread of the run (hundreds, at 256
    in flight), 6 ms of the run's CPU each time."""

    def __init__(self):
        self._pids = _tree(os.getpid())
        self.peak = self.base = self._now()
        self._stop = threading.Event()
        self._t = threading.Thread(target=self._run, daemon=True)

    def _now(self) -> float:
        return sum(_rss_mb(p) for p in self._pids)

    def _run(self) -> None:
        n = 0
        while not self._stop.wait(0.2):
            n += 1
            if n % 5 == 0:
                self._pids = _tree(os.getpid())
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


def usable_cores() -> int:
    """The cores this process may run on (its affinity; all of the machine's otherwise)."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def time_split(out: Path, rows: list[dict]) -> dict:
    """Where the episodes' wall time went, from their traces: per model call as the planner saw
    it, and per episode apart from its calls (of which the skills' and the images' share)."""
    lat, rest, exe, ren = [], [], [], []
    for r in rows:
        if not r.get("trace"):
            continue
        t = json.loads((out / r["trace"]).read_text())
        calls = [c.get("latency_s") or 0.0 for s in t["steps"] for c in (s.get("trace") or {}).get("calls", [])]
        lat += calls
        rest.append(r["wall_s"] - sum(calls))
        exe.append(sum(s.get("exec_s") or 0.0 for s in t["steps"]))
        ren.append(sum(s.get("render_s") or 0.0 for s in t["steps"]))

    def mean(xs):
        return round(sum(xs) / len(xs), 3) if xs else None

    return {"call_latency_s_mean": mean(lat), "call_latency_s_max": round(max(lat), 3) if lat else None,
            "harness_s_per_episode": mean(rest), "skill_s_per_episode": mean(exe), "render_s_per_episode": mean(ren)}


@contextlib.contextmanager
def _environ(values: dict[str, str | None]):
    """Each ``$name`` of ``values`` set to its value for the block (None or empty: left unset),
    then as it was."""
    old = {name: os.environ.get(name) for name in values}
    for name, value in values.items():
        if value:
            os.environ[name] = value
        else:
            os.environ.pop(name, None)
    try:
        yield
    finally:
        for name, value in old.items():
            if value is None:
                os.environ.pop(name, None)
            else:
                os.environ[name] = value


def bench_sweep(latency_s: float = 2.0, concurrency: int = 32, workers: int = 1, planner: str = "cot-sc-sa",
                tasks: str = "quarc", limit: int | None = None, sim: str = "mujoco", physics: str = "fast",
                image_size=(960, 540), out: str | None = None, seeds: int = 1, worlds: str | None = None,
                slots: str | None = None, pool: str | None = None, log=print) -> dict:
    """One sweep (see the module). ``seeds``: each task that many times (seeds 0..N-1: episodes
    of one scene, as a sweep with several seeds, planners or phrasings has); ``worlds``: the
    pool of worlds per worker process for the run (``$QUARC_WORLDS``: ``auto``, a number, 0 for
    none; None: as the environment says); ``slots``: the episodes of a worker process that compute
    at once (``$QUARC_SLOTS``: ``auto``, a number, 0 for no limit; None: as the environment says);
    ``pool``: where the pool's worlds run (``$QUARC_POOL``: ``auto``, ``threads``, ``processes``;
    None: as the environment says)."""
    load0 = os.getloadavg()
    setting = os.environ.get(SIZE_ENV) if worlds is None else str(worlds)
    slot_setting = os.environ.get(SLOTS_ENV) if slots is None else str(slots)
    pool_setting = os.environ.get(MODE_ENV) if pool is None else str(pool)
    env = {SIZE_ENV: setting, SLOTS_ENV: slot_setting, MODE_ENV: pool_setting}
    with _environ(env):
        check_environment()  # before the server starts
    server, url = start_server(latency_s, tasks)
    tmp = None
    try:
        if out is None:
            tmp = tempfile.TemporaryDirectory(prefix="quarc-sweep-")
            out = str(Path(tmp.name) / "run")
        cfg = EvalConfig(tasks=tasks, planners=[planner], model=MODEL_NAME, base_url=url,
                         model_options={"vision": True, "max_retries": 0}, limit=limit, workers=workers,
                         concurrency=concurrency, sim=sim, physics=physics, image_size=image_size, cache="off",
                         seeds=list(range(max(1, int(seeds)))),
                         out=out, progress=False, stop_after_unreachable=0)
        cpu0 = _cpu_s()
        with _MemoryWatch() as mem, _environ(env):
            t0 = time.time()
            summary = run_eval(cfg, log=lambda m: None)
            # to the last row written (the report made after it is not the sweep's)
            wall = (Path(out) / "results.jsonl").stat().st_mtime - t0
        load = os.getloadavg()
        rows = list(read_results(Path(out) / "results.jsonl"))
        split = time_split(Path(out), rows)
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
    cores = usable_cores()
    calls = [int(r["model_calls"]) for r in rows]
    bound = n / model_bound_makespan(calls, latency_s, in_flight) * 60 if n else 0.0
    rate = n / wall * 60 if wall > 0 else 0.0
    cpu_bound = cores * 60 * n / cpu if cpu > 0 else 0.0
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
        "not_run": summary.get("not_run", 0), "cpu_s_per_episode": round(cpu / max(1, n), 3),
        "cores": cores, "cores_used": round(cpu / wall, 2) if wall > 0 else None,
        "cpu_bound_episodes_per_minute": round(cpu_bound, 2) if cpu_bound else None,
        "ratio_to_lower_bound": round(rate / min(bound, cpu_bound), 3) if bound and cpu_bound else None,
        "bound_by": ("model" if bound <= cpu_bound else "cpu") if bound and cpu_bound else None,
        "load_average_before": [round(x, 2) for x in load0], "seeds": max(1, int(seeds)),
        "worlds": setting or "default", "slots": slot_setting or "auto", "pool": pool_setting or "auto", **split,  # (unset: a pool only where worlds of their own would not fit)
    }


#: Resident memory at which a level of :func:`bench_sweep_levels` is stopped (~16 GB, a laptop's).
MAX_RSS_MB = 16 * 1024


def _tree(pid: int) -> list[int]:
    """``pid`` and every process below it (a level's run, its server, its worker processes)."""
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        out.append(p)
        try:
            threads = list(Path(f"/proc/{p}/task").iterdir())
        except OSError:  # ended meanwhile
            continue
        for task in threads:
            try:
                todo += [int(k) for k in (task / "children").read_text().split()]
            except OSError:
                pass
    return out


def _level_main(kw: dict, conn) -> None:
    try:
        conn.send(("ok", bench_sweep(**kw)))
    except QuarcError as e:
        conn.send(("error", str(e)))
    except BaseException as e:  # noqa: BLE001 - said by the parent, whose level it is
        conn.send(("error", f"{type(e).__name__}: {e}"))
    finally:
        conn.close()


def _run_level(kw: dict, max_rss_mb: float, poll_s: float = 0.5) -> dict:
    """One level in a fresh spawned process, watched: killed (it and its children) once their
    resident memory passes ``max_rss_mb``."""
    ctx = mp.get_context("spawn")
    recv, send = ctx.Pipe(duplex=False)
    p = ctx.Process(target=_level_main, args=(kw, send), daemon=False)
    p.start()
    send.close()
    peak, t0 = 0.0, time.monotonic()
    try:
        while not recv.poll(poll_s):
            if not p.is_alive():
                break
            pids = _tree(p.pid)
            rss = sum(_rss_mb(q) for q in pids)
            peak = max(peak, rss)
            if rss > max_rss_mb:
                for q in reversed(pids):  # its own processes only, by id
                    with contextlib.suppress(ProcessLookupError):
                        os.kill(q, signal.SIGKILL)
                p.join(10)
                return {"stopped": f"resident memory passed {max_rss_mb:.0f} MB ({rss:.0f} MB) "
                                   f"{time.monotonic() - t0:.0f} s into the level", "peak_rss_mb": round(peak, 1)}
        status, res = recv.recv() if recv.poll(0) else ("error", f"the level's process ended (exit {p.exitcode})")
    except EOFError:
        status, res = "error", f"the level's process ended (exit {p.exitcode})"
    finally:
        p.join(30)
        if p.is_alive():
            p.kill()
            p.join(5)
        recv.close()
    if status != "ok":
        raise QuarcError(f"the sweep at {kw.get('concurrency')} in flight per worker: {res}")
    return res


def bench_sweep_levels(levels: list[int], max_rss_mb: float = MAX_RSS_MB, log=lambda m: None, **kw) -> dict:
    """:func:`bench_sweep` at each number of episodes in flight per worker in ``levels``, each in a
    fresh process. A level that passes ``max_rss_mb``, or would by the memory per episode of the
    level before it, is stopped and said; no higher level runs after it."""
    if not levels or len(set(levels)) != len(levels) or any(int(k) < 1 for k in levels):
        raise QuarcError(f"the levels of a sweep are distinct whole numbers >= 1, got {levels}")
    out, stopped = [], None
    for k in levels:
        entry = {"concurrency": k, "in_flight": k * kw.get("workers", 1)}
        if stopped is not None:
            out.append({**entry, "stopped": f"not run: {stopped}"})
            continue
        if out and out[-1].get("mb_per_episode") is not None:
            prev = out[-1]
            need = prev["rss_before_mb"] + prev["mb_per_episode"] * entry["in_flight"]
            if need > max_rss_mb:
                stopped = (f"at {prev['mb_per_episode']:g} MB per episode in flight (measured at "
                           f"{prev['in_flight']}) {entry['in_flight']} would need ~{need:.0f} MB, over {max_rss_mb:.0f}")
                out.append({**entry, "stopped": stopped})
                log(f"{k} in flight: {stopped}")
                continue
        res = _run_level({**kw, "concurrency": k}, max_rss_mb)
        prev = next((r for r in reversed(out) if r.get("peak_rss_mb") is not None and "stopped" not in r), None)
        if prev is not None and "stopped" not in res and res["in_flight"] > prev["in_flight"]:
            # what one more episode in flight costs: mb_per_episode also shares out the process's fixed cost
            res["mb_per_added_episode"] = round((res["peak_rss_mb"] - prev["peak_rss_mb"])
                                                / (res["in_flight"] - prev["in_flight"]), 2)
        if "stopped" in res:
            stopped = f"the level at {k} was stopped: {res['stopped']}"
            log(f"{k} in flight: {res['stopped']}")
        else:
            log(level_line(res))
        out.append({**entry, **res})
    return {"levels": out, "max_rss_mb": max_rss_mb, "cores": usable_cores(), "machine": machine()}


def level_line(r: dict) -> str:
    """One level, as the command prints it."""
    return (f"{r['in_flight']} in flight: {r['episodes_per_minute']} episodes/min, model-bound "
            f"{r['model_bound_episodes_per_minute']} ({r['ratio']:.0%}), CPU-bound {r['cpu_bound_episodes_per_minute']} "
            f"({r['cpu_s_per_episode']} CPU-s per episode on {r['cores']} cores, {r['cores_used']} used): {r['ratio_to_lower_bound']:.0%} of "
            f"the lower; {r['mb_per_episode']} MB per episode"
            + (f" ({r['mb_per_added_episode']} MB per episode added since the level before)" if "mb_per_added_episode" in r else "")
            + f", peak RSS {r['peak_rss_mb'] / 1024:.1f} GB")
