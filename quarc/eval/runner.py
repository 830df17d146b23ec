"""The benchmark runner: every (task, planner, seed) episode closed loop, in parallel, resumable.

Each episode runs in a worker (the process itself with one worker, a process pool with more, or
a Ray cluster with ``backend="ray"``). A worker writes the episode's trace file and images, then
returns its result row; only the parent appends rows to ``results.jsonl``. A kill at any moment
loses at most the episodes in flight: ``--resume`` reruns exactly those.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import hashlib
import json
import multiprocessing as mp
import os
import platform
import signal
import subprocess
import sys
import tempfile
import threading
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path

from quarc.errors import Interrupted, QuarcError, Terminated
from quarc.eval.breaker import CircuitBreaker
from quarc.eval.inflight import in_processes, in_threads
from quarc.eval import pool as world_pool
from quarc.eval.episode import run_episode
from quarc.eval.robustness import robustness, robustness_fields
from quarc.eval.live import LiveEpisode, run_marker
from quarc.eval.lock import run_lock
from quarc.eval.progress import Progress
from quarc.eval.results import ResultsWriter, episode_id, file_id, read_results, write_json_atomic
from quarc.eval.rows import error_kind, row_line, tags
from quarc.eval.runconfig import (PAPER_IMAGE_SIZE, RUN_FORMAT, check_config, concurrency, prepare_folder,
                                  read_run_record, waits_on_server)
from quarc.eval.summary import write_outputs
from quarc.files import is_scratch, write_atomic, write_content_addressed
from quarc.models.local import THREADS_ENV, cpu_count
from quarc.models.registry import BACKENDS, backend_name, create_cached, default_constrain
from quarc.secrets import public_options, public_url
from quarc.planners.prompts import prompt_hash
from quarc.planners.registry import create_for_run as create_planner
from quarc.planners.registry import factory, needs_model
from quarc.suites import load_tasks
from quarc.suites.variants import expand, expand_all
from quarc.tasks.model import Category
from quarc.tasks.variants import SEP, base_id
from quarc.world.worlds import WORLDS

#: Fields that decide which episodes a run holds; a resumed run must match them.
_IDENTITY = ("tasks", "planners", "model", "base_url", "categories", "task_ids", "limit", "seeds", "sim", "physics",
             "temperature", "max_tokens", "constrain", "knowledge", "max_replans", "samples", "extra_steps", "image_size",
             "model_options", "faults", "perturb", "paraphrases", "jitter", "variant_seed", "preset")

#: Backend options that change how a request is made, not what it answers: not part of a run's identity.
_TRANSPORT_OPTIONS = ("timeout", "max_retries", "key_env", "base_url", "rpm", "tpm", "pause_file")


@dataclass
class EvalConfig:
    tasks: str = "quarc"  # suite name, task file or folder
    planners: list[str] = field(default_factory=lambda: ["cot-sc-sa"])
    model: str = "local"  # "local" (embedded Gemma), an OpenAI-compatible model name, "replay:FILE", ...
    base_url: str | None = None  # OpenAI-compatible server (credentials in it are used, never recorded: public_record)
    model_options: dict = field(default_factory=dict)  # backend options (timeout, max_retries, key_env, vision, ...)
    categories: list[str] = field(default_factory=list)  # empty: all five
    task_ids: list[str] = field(default_factory=list)  # empty: all
    limit: int | None = None  # at most this many tasks per category
    seeds: list[int] = field(default_factory=lambda: [0])
    workers: int = 1
    concurrency: int | None = None  # episodes in flight per worker (a model behind a server); None: 1
    backend: str = "local"  # "local" (processes) or "ray"
    ray_address: str | None = None  # an existing Ray cluster; None starts a local one
    out: str = "runs/eval"
    resume: bool = False
    retry_errors: bool = False  # with resume: run again the episodes that ended in an error
    sim: str = "mujoco"  # "mujoco" or "symbolic"
    physics: str = "fast"
    image_size: tuple[int, int] | None = PAPER_IMAGE_SIZE  # observation images (the paper's 1920x1080); None: none
    video: bool = False
    temperature: float = 0.0
    max_tokens: int | None = None
    constrain: bool | None = None  # grammar-constrained answers; None: on for the embedded model
    knowledge: bool | None = None  # tell the suite's scene facts (Task.knowledge); None: the planner's default
    cache: str = "readwrite"  # off | read | write | readwrite
    cache_path: str = ".quarc-cache/models.sqlite"
    max_replans: int = 5
    samples: int = 5
    extra_steps: int = 3
    progress: bool = True
    stop_after_unreachable: int = 3  # stop scheduling after this many episodes in a row cannot reach the model (0: never)
    faults: dict = field(default_factory=dict)  # execution faults, name -> P (quarc.world.faults); empty: none
    perturb: dict = field(default_factory=dict)  # perception perturbations, name -> P (quarc.world.perception)
    paraphrases: int = 0  # K phrasings per task (the task's own first; 0: only its own), quarc.suites.variants
    jitter: int = 0  # N layouts per task (the task's own first; 0: only its own)
    variant_seed: int = 0  # draws other phrasings and layouts
    preset: str | None = None  # the named settings the run was made with (quarc.eval.paper.PRESETS: "paper")

    def identity(self) -> dict:
        d = public_record(dataclasses.asdict(self))  # as config.json holds it (a resume compares the two)
        d["model_options"] = {k: v for k, v in sorted((d.get("model_options") or {}).items())
                              if k not in _TRANSPORT_OPTIONS and v is not None}
        return {k: (list(d[k]) if isinstance(d[k], tuple) else d[k]) for k in _IDENTITY}


def public_record(d: dict) -> dict:
    """A run's configuration (``dataclasses.asdict`` of an :class:`EvalConfig`) as it is recorded
    and shown: the base URL without user, password or credential-like query values, the model
    options without the values of credential-like names (:func:`quarc.secrets.public_options`).
    The one place a configuration is redacted; the writers guard the rest (:mod:`quarc.files`)."""
    d = dict(d)
    d["base_url"] = public_url(d.get("base_url"))
    d["model_options"] = public_options(d.get("model_options") or {})
    return d


# --- episodes -------------------------------------------------------------------------------
def select_tasks(cfg: EvalConfig):
    ts = load_tasks(cfg.tasks)
    tasks = ts.select(categories=cfg.categories or None, ids=cfg.task_ids or None)
    if cfg.limit is not None:
        per: dict = {}
        kept = []
        for t in tasks:
            per[t.category] = per.get(t.category, 0) + 1
            if per[t.category] <= cfg.limit:
                kept.append(t)
        tasks = kept
    if tasks and (cfg.paraphrases or cfg.jitter):
        tasks = expand_all(tasks, cfg.paraphrases, cfg.jitter, cfg.variant_seed)
        for t in tasks:  # episodes run in this process (one local worker) take them from here
            for s in cfg.seeds:  # (variants exist for the built-in suites only, which no seed changes)
                _WORKER.setdefault(_variants_key(cfg, s, t.variant_of), {})[t.id] = t
    if not tasks:
        if not ts.tasks and ts.invalid:
            first = ts.invalid[0]
            raise QuarcError(f"{ts.source} holds no usable task: {len(ts.invalid)} invalid (the first, {first.id}: "
                             f"{first.error}; all: quarc tasks list --tasks {cfg.tasks})")
        raise QuarcError(f"no task of {ts.source} matches the selection")
    return ts, tasks


def episode_keys(cfg: EvalConfig, tasks) -> list[tuple[str, str, int]]:
    return [(p, t.id, s) for p in cfg.planners for s in cfg.seeds for t in tasks]


def expected_rows(cfg: EvalConfig, keys) -> dict[tuple, str | None]:
    """The episodes of the run, as :func:`~quarc.eval.results.read_results` checks rows against
    them: ``(task, planner, seed) -> the model name its row carries``."""
    return {(t, p, s): _model_name(cfg, p) for p, t, s in keys}


def run_episodes(cfg: EvalConfig) -> dict[tuple, str | None]:
    """:func:`expected_rows` of the run ``cfg`` describes (its task source is read again)."""
    _, tasks = select_tasks(cfg)
    return expected_rows(cfg, episode_keys(cfg, tasks))


# --- worker side ----------------------------------------------------------------------------
_WORKER: dict = {}


_WORKER_LOCK = threading.Lock()  # the episodes of a process's threads share its model and tasks


def _memo(key: tuple, make):
    """``_WORKER[key]``, made by ``make()`` the first time (once, whichever thread asks first)."""
    with _WORKER_LOCK:
        if key not in _WORKER:
            _WORKER[key] = make()
        return _WORKER[key]


def _model_for(cfg: EvalConfig):
    opts = {k: v for k, v in (cfg.model_options or {}).items() if v is not None}
    for k in ("rpm", "tpm"):  # the run's budget, shared out between its processes (each has one limiter)
        if opts.get(k) and cfg.workers > 1:
            opts[k] = max(1, opts[k] // cfg.workers)
    key = ("model", cfg.model, cfg.base_url, json.dumps(opts, sort_keys=True, default=str), cfg.cache, cfg.cache_path)
    return _memo(key, lambda: create_cached(cfg.model, cache=cfg.cache, cache_path=cfg.cache_path,
                                            base_url=cfg.base_url, **opts))


def _tasks_for(cfg: EvalConfig, seed: int):
    return _memo(("tasks", cfg.tasks, seed), lambda: load_tasks(cfg.tasks, seed=seed))


def _variants_key(cfg: EvalConfig, seed: int, base: str) -> tuple:
    return ("variants", cfg.tasks, seed, base, cfg.paraphrases, cfg.jitter, cfg.variant_seed)


def _task_for(cfg: EvalConfig, seed: int, task_id: str):
    """The task an episode runs: from the source, or a variant made again from it (the same for
    the same run: variants are seeded)."""
    if not (cfg.paraphrases or cfg.jitter) or SEP not in task_id:
        return _tasks_for(cfg, seed).get(task_id)
    base = _tasks_for(cfg, seed).get(base_id(task_id))
    variants = _memo(_variants_key(cfg, seed, base_id(task_id)),
                     lambda: {t.id: t for t in expand(base, cfg.paraphrases, cfg.jitter, cfg.variant_seed)})
    try:
        return variants[task_id]
    except KeyError:
        raise QuarcError(f"{task_id} is no variant of this run") from None


def planner_settings(cfg: EvalConfig) -> dict:
    """The run's settings a planner may take (each planner class says which in ``run_settings``)."""
    constrain = cfg.constrain if cfg.constrain is not None else default_constrain(cfg.model)
    return {"temperature": cfg.temperature, "max_tokens": cfg.max_tokens, "constrain": constrain,
            "knowledge": cfg.knowledge,
            "max_replans": cfg.max_replans, "samples": cfg.samples}


def _planner(cfg: EvalConfig, name: str):
    model = _model_for(cfg) if needs_model(name) else None
    return create_planner(name, planner_settings(cfg), model), model


def run_one(cfg_dict: dict, key: tuple[str, str, int]) -> dict:
    """Run one episode and write its trace; returns the result row. Runs in a worker.

    Whatever goes wrong around the episode (a model server that cannot be reached, a world that
    cannot be built) becomes a failed row with the error, so that the run goes on.
    """
    try:
        return _run_one(cfg_dict, key)
    except Exception as e:  # noqa: BLE001 - recorded, not raised
        cfg = EvalConfig(**cfg_dict)
        planner_name, task_id, seed = key
        try:
            cat = Category.parse(task_id.split("/")[0]).title if "/" in task_id else ""
        except QuarcError:
            cat = ""
        msg = f"{type(e).__name__}: {e}"
        return {"task": task_id, "category": cat, "planner": planner_name, "model": _model_name(cfg, planner_name),
                "seed": seed, "success": False, "reasons": [f"the episode could not run: {msg}"], "steps": 0,
                "reference_steps": None, "model_calls": 0, "tokens": 0, "cost_usd": None, "wall_s": 0.0, "trace": None,
                "plan": [], "done": False, "error": msg, "error_kind": error_kind(e), "calls_per_step": 0.0}


def _model_name(cfg: EvalConfig, planner_name: str) -> str | None:
    """The model a planner of this run talks to: recorded on every row (None: a model-free planner)."""
    try:
        return cfg.model if needs_model(planner_name) else None
    except QuarcError:
        return None


def _run_one(cfg_dict: dict, key: tuple[str, str, int]) -> dict:
    cfg = EvalConfig(**cfg_dict)
    planner_name, task_id, seed = key
    eid = episode_id(planner_name, task_id, seed)
    out = Path(cfg.out)
    task = _task_for(cfg, seed, task_id)
    t0 = time.perf_counter()
    world = planner = video = video_part = None
    live = LiveEpisode(out, eid, {"task": task.id, "category": task.category.title, "planner": planner_name,
                                  "seed": seed, "instruction": task.instruction, "objects": task.object_list()})
    ran = False
    try:
        planner, model = _planner(cfg, planner_name)
        world = world_pool.world_for(cfg.sim, task, {"physics": cfg.physics}, video=cfg.video)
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
    calls = [c for s in ep.steps for c in s.trace.get("calls", [])]
    costs = [c.get("cost_usd") for c in calls]
    cost = None if any(c is None for c in costs) and calls else round(sum(c or 0.0 for c in costs), 6)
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
    steps = max(ep.verdict.steps, 1)
    return {
        "task": ep.task.id, "category": ep.task.category.title, "planner": ep.planner, "model": model_name,
        "seed": seed, "success": ep.verdict.success, "reasons": list(ep.verdict.reasons), "steps": ep.verdict.steps,
        "reference_steps": ep.verdict.reference_steps, "model_calls": len(calls),
        "tokens": sum(c.get("prompt_tokens", 0) + c.get("completion_tokens", 0) for c in calls),
        "cost_usd": cost, "wall_s": round(wall, 3), "trace": trace_rel, "plan": ep.plan, "done": ep.done,
        "error": ep.error, "error_kind": ep.error_kind if ep.error else None, "calls_per_step": round(len(calls) / steps, 3),
        "cached_calls": sum(1 for c in calls if c.get("cached")),
        "images_dropped": sum(c.get("images_dropped", 0) for c in calls),
        "discrepancies": sum(1 for s in ep.steps if "discrepancy" in s.trace),
        "replans": sum(s.trace.get("replans", 0) for s in ep.steps),
        "infeasible_executed": sum(1 for s in ep.steps if s.outcome is not None and not s.outcome.feasible),
        **tags(ep.task),
        **robustness_fields(cfg, ep),
        **ep.reachability,
    }



# --- parent side ----------------------------------------------------------------------------
def _versions() -> dict:
    out = {"python": sys.version.split()[0], "platform": platform.platform()}
    for pkg in ("quarc", "mujoco", "numpy", "openai", "llama-cpp-python", "ray", "gymnasium", "PyYAML"):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            pass
    return out


def _git_revision() -> str | None:
    try:
        root = Path(__file__).resolve().parents[2]
        r = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True, timeout=10)
        if r.returncode == 0:
            dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
                                   capture_output=True, text=True, timeout=10).stdout.strip()
            return r.stdout.strip() + ("+dirty" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        pass
    return None


def tasks_digest(tasks) -> str:
    """A digest of what the tasks ask (id, category, instruction, answer, bowls, tool; not where
    they were read from): a resumed run must judge the same tasks as the run it continues."""
    content = [{k: v for k, v in dataclasses.asdict(t).items() if k not in ("source", "notes")} for t in tasks]
    return hashlib.sha256(json.dumps(content, sort_keys=True, default=str).encode()).hexdigest()[:16]


def _config_record(cfg: EvalConfig, n_episodes: int, ts=None, tasks=None) -> dict:

    d = public_record(dataclasses.asdict(cfg))
    d.pop("progress", None)
    suite = {"source": ts.source, "version": ts.version, "tasks": len(ts.tasks), "invalid": len(ts.invalid)} if ts else None
    if suite is not None and tasks is not None:
        suite["digest"] = tasks_digest(tasks)
    return {"format": RUN_FORMAT, "config": d, "episodes": n_episodes, "suite": suite, "versions": _versions(), "git_revision": _git_revision(),
            "machine": {"cpus": os.cpu_count(), "node": platform.node()}, "api_key_set": bool(os.environ.get((cfg.model_options or {}).get("key_env") or "OPENAI_API_KEY"))}


def run_eval(cfg: EvalConfig, log=print) -> dict:
    """Run (or resume) the evaluation ``cfg``; returns the summary. Writes everything under ``cfg.out``.

    Refuses (:class:`QuarcError`, one line) a configuration that cannot run or has options that
    would do nothing, a folder it may not write into, and a resume with other settings. A
    Ctrl-C keeps every finished episode and raises :class:`~quarc.errors.Interrupted`.
    """
    check_config(cfg)
    ts, tasks = select_tasks(cfg)
    with folder_lock(cfg, "eval --resume" if cfg.resume else "eval"):
        return _run_eval(cfg, ts, tasks, log)


@contextlib.contextmanager
def folder_lock(cfg: EvalConfig, command: str = "eval"):
    """The run folder's lock (:func:`quarc.eval.lock.run_lock`: one writer per folder) for the
    block. A folder the run may not write into is refused first, so that nothing (not even the
    lock's file) is made in it; the run checks it again once it holds the lock."""
    prepare_folder(Path(cfg.out), cfg.resume, log=lambda m: None)
    with run_lock(cfg.out, command) as path:
        yield path


def _run_eval(cfg: EvalConfig, ts, tasks, log) -> dict:
    out = Path(cfg.out)
    results_path = out / "results.jsonl"
    keys = episode_keys(cfg, tasks)
    if prepare_folder(out, cfg.resume, log):
        rec, old = read_run_record(out)
        old_cfg = EvalConfig(**old.model_dump())
        old_id = old_cfg.identity()
        if old_id != cfg.identity():
            diff = [k for k in _IDENTITY if old_id.get(k) != cfg.identity().get(k)]
            raise QuarcError(f"--resume: the run in {out} was made with other settings ({', '.join(diff)})")
        was = (rec.suite or {}).get("digest")  # absent in runs made before tasks were digested
        if was and was != tasks_digest(tasks):
            raise QuarcError(f"--resume: the tasks of {cfg.tasks} changed since the run in {out} started (its rows "
                             "judged other tasks); restore them, or start a new run in another --out")
    _writable_folder(out)
    _clear_scratch(out)
    done_rows = read_results(results_path, repair=True, expected=expected_rows(cfg, keys))
    for w in done_rows.warnings:
        log(f"warning: {w} (kept in {out / 'results.corrupt.jsonl'})")
    if cfg.retry_errors and any(r.get("error") for r in done_rows):
        done_rows = [r for r in done_rows if not r.get("error")]
        write_atomic(results_path, "".join(row_line(r, "eval") for r in done_rows), fsync=True)
    done = {episode_id(r["planner"], r["task"], r["seed"]) for r in done_rows}
    todo = [k for k in keys if episode_id(*k) not in done]
    write_json_atomic(out / "config.json", _config_record(cfg, len(keys), ts, tasks))
    if ts.invalid:
        write_json_atomic(out / "invalid_tasks.json", [dataclasses.asdict(i) for i in ts.invalid])
    elif (out / "invalid_tasks.json").exists():  # a resumed run whose task files were mended since
        (out / "invalid_tasks.json").unlink()
    progress = Progress(total=len(keys), done_rows=done_rows, enabled=cfg.progress, log=log)
    cfg_dict = dataclasses.asdict(cfg)
    rows = list(done_rows)
    breaker = CircuitBreaker(cfg.stop_after_unreachable)
    try:
        with _sigterm_as_interrupt(), ResultsWriter(results_path) as writer, \
                run_marker(out, len(keys), len(done_rows), cfg.workers), _shared_pauses(cfg, cfg_dict):
            for row in _execute(cfg, cfg_dict, todo, stop=breaker.tripped):
                writer.write(row)
                rows.append(row)
                progress.update(row)
                breaker.record(row)
    except KeyboardInterrupt as e:
        progress.close()
        kept = len(read_results(results_path))  # what is on disk, whenever the interrupt came
        word, code = ("terminated", 143) if isinstance(e, Terminated) else ("interrupted", 130)
        raise Interrupted(f"{word}; {kept} episode(s) kept in {results_path}; --resume continues", code) from None
    progress.close()
    summary = write_outputs(cfg, rows, out, log=log)
    summary["not_run"] = len(keys) - len(rows)
    summary["stopped"] = breaker.message(len(keys) - len(rows)) if breaker.open else None
    if summary["stopped"]:
        log(summary["stopped"])
    return summary


@contextlib.contextmanager
def _shared_pauses(cfg: EvalConfig, cfg_dict: dict):
    """With several local worker processes and a model behind a server, a 429 in one pauses the
    requests of all of them: their limiters share a pause file (a temp file, removed after)."""
    if cfg.backend != "local" or cfg.workers <= 1 or not waits_on_server(cfg):
        yield
        return
    fd, path = tempfile.mkstemp(prefix="quarc-pause-")
    os.close(fd)
    cfg_dict["model_options"] = {**(cfg_dict.get("model_options") or {}), "pause_file": path}
    try:
        yield
    finally:
        Path(path).unlink(missing_ok=True)


@contextlib.contextmanager
def _sigterm_as_interrupt():
    """While episodes run, SIGTERM (``kill``, a job scheduler's stop) raises :class:`Terminated`
    where Ctrl-C raises KeyboardInterrupt: the pool's workers are stopped (otherwise they outlive
    the run, idle) and the finished episodes are kept. Only the main thread can take signals."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def _raise(signum, frame):
        raise Terminated()

    old = signal.signal(signal.SIGTERM, _raise)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)


def _clear_scratch(out: Path) -> None:
    """Remove the temporary files of whole-file writes that a kill -9 left in the run folder (the
    run holds its lock: no other process is writing one)."""
    for p in out.rglob(".*.tmp"):
        if is_scratch(p.name) and p.is_file():
            p.unlink(missing_ok=True)


def _writable_folder(out: Path) -> None:
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / f".quarc-write-test-{os.getpid()}"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as e:
        raise QuarcError(f"cannot write into --out {out}: {e.strerror or e}") from None


def _init_worker(workers: int) -> None:
    """A worker process of the local pool: an embedded model in it gets its share of the CPUs
    (``$QUARC_THREADS``, unless set), so that the workers' llama.cpp threads do not outnumber
    the cores."""
    if not os.environ.get(THREADS_ENV):
        os.environ[THREADS_ENV] = str(max(1, cpu_count() // max(1, workers)))


def _worker_start(workers: int) -> None:
    """The initializer of a pool worker: Ctrl-C is the parent's to handle (it ends the workers
    and keeps what finished), not a traceback from every worker."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _init_worker(workers)


def _warm(cfg_dict: dict) -> None:
    """Import the run's world, planners and model backend in this thread before episodes start in
    threads (a module imported by several threads at once may be seen half made)."""
    cfg = EvalConfig(**cfg_dict)
    WORLDS.load(cfg.sim)
    for p in cfg.planners:
        factory(p)
    if any(needs_model(p) for p in cfg.planners):
        opts = {"base_url": cfg.base_url} if cfg.base_url else {}
        BACKENDS.load(backend_name(cfg.model, **opts))


def _threaded_worker_start(workers: int, cfg_dict: dict) -> None:
    _worker_start(workers)
    _warm(cfg_dict)
    world_pool.activate(world_pool.pool_size(cpu_count() // max(1, workers)))  # the worlds its episodes share


def _execute(cfg: EvalConfig, cfg_dict: dict, todo, stop=lambda: False):
    """Yield result rows as episodes finish; no new episode starts once ``stop()`` is true.

    At most ``workers x concurrency`` episodes are in flight (so that a stop acts at once, and an
    interrupt loses at most those): :mod:`quarc.eval.inflight`."""
    if not todo:
        return
    if cfg.backend == "ray":
        yield from _execute_ray(cfg, cfg_dict, todo, stop)
        return
    if cfg.backend != "local":
        raise QuarcError(f"unknown backend {cfg.backend!r} (local or ray)")
    k = concurrency(cfg)
    if cfg.workers <= 1 and k > 1:
        _warm(cfg_dict)
        with world_pool.serving(world_pool.pool_size(cpu_count())):  # one world per core, shared by the episodes in flight
            yield from in_threads(functools.partial(run_one, cfg_dict), todo, k, stop)
        return
    if k > 1:
        yield from in_processes(functools.partial(run_one, cfg_dict), todo, cfg.workers, k, stop,
                                init=_threaded_worker_start, init_args=(cfg.workers, cfg_dict))
        return
    if cfg.workers <= 1:
        for key in todo:
            if stop():
                return
            yield run_one(cfg_dict, key)
        return
    pool = ProcessPoolExecutor(max_workers=cfg.workers, mp_context=mp.get_context("spawn"),
                               initializer=_worker_start, initargs=(cfg.workers,))
    queue = list(todo)
    pending: dict = {}
    try:
        while queue or pending:
            while queue and len(pending) < cfg.workers and not stop():
                k = queue.pop(0)
                pending[pool.submit(run_one, cfg_dict, k)] = k
            if not pending:
                break
            finished, _ = wait(pending, return_when=FIRST_COMPLETED)
            for f in finished:
                pending.pop(f)
                yield f.result()
    except BaseException:
        # Ctrl-C or a stop from the consumer: the episodes in flight are not recorded (--resume
        # reruns them); the workers ignore SIGINT, so they are ended here.
        for proc in list(getattr(pool, "_processes", {}).values()):
            proc.terminate()
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    pool.shutdown()


def _execute_ray(cfg: EvalConfig, cfg_dict: dict, todo, stop=lambda: False):
    try:
        import ray  # heavy, and only for --backend ray
    except ImportError as e:
        raise QuarcError("--backend ray needs the 'ray' package (pip install 'quarc[eval]')") from e
    started = False
    if not ray.is_initialized():
        if cfg.ray_address:
            ray.init(address=cfg.ray_address, log_to_driver=False)
        else:
            ray.init(num_cpus=max(1, cfg.workers), include_dashboard=False, log_to_driver=False,
                     runtime_env={"env_vars": {"MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}})
        started = True
    try:
        remote = ray.remote(num_cpus=1)(run_one)
        queue = list(todo)
        refs: list = []
        window = max(1, cfg.workers) * 2
        while queue or refs:
            while queue and len(refs) < window and not stop():
                refs.append(remote.remote(cfg_dict, queue.pop(0)))
            if not refs:
                break
            ready, refs = ray.wait(refs, num_returns=1)
            for r in ready:
                yield ray.get(r)
    finally:
        if started:
            ray.shutdown()
