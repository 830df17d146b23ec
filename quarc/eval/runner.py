"""The benchmark runner: every (task, planner, seed) episode closed loop, in parallel, resumable.

The parent's side of a run: :func:`run_eval` checks the configuration, selects the tasks
(:mod:`quarc.eval.selection`), takes the run folder's lock, compares a resumed run with the one it
continues, writes ``config.json``, and appends each row as its episode finishes; the episodes run
in workers (:mod:`quarc.eval.execute`: threads of this process, worker processes, or a Ray
cluster; :mod:`quarc.eval.worker` sets a worker up, :mod:`quarc.eval.episode_run` runs one
episode). A worker writes the episode's trace file and images, then returns its result row; only
the parent appends rows to ``results.jsonl``. A kill at any moment loses at most the episodes in
flight: ``--resume`` reruns exactly those.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import json
import os
import platform
import signal
import subprocess
import sys
import tempfile
import threading
from importlib import metadata
from pathlib import Path

from quarc import gate
from quarc.errors import Interrupted, QuarcError, Terminated
from quarc.eval import pool as world_pool
from quarc.eval.breaker import CircuitBreaker
from quarc.eval.execute import execute
from quarc.eval.live import run_marker
from quarc.eval.lock import run_lock
from quarc.eval.progress import Progress
from quarc.eval.results import EpisodeKey, ResultsWriter, read_results, write_json_atomic
from quarc.eval.rows import row_line
from quarc.eval.runconfig import (RUN_FORMAT, EvalConfig, check_config, prepare_folder, public_record,  # noqa: F401
                                  read_run_record, waits_on_server)
from quarc.eval.selection import episode_keys, expected_rows, run_episodes, select_tasks  # noqa: F401
from quarc.eval.summary import write_outputs
from quarc.eval.worker import planner_settings  # noqa: F401
from quarc.files import is_scratch, write_atomic

#: The names the runner's users import from here (the configuration, the selection, the settings
#: a planner takes): each is defined in the module named beside it.
__all__ = ["EvalConfig", "public_record", "select_tasks", "run_episodes", "episode_keys", "expected_rows",
           "planner_settings", "run_eval", "folder_lock", "tasks_digest"]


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
    d = cfg.record()
    suite = {"source": ts.source, "version": ts.version, "tasks": len(ts.tasks), "invalid": len(ts.invalid)} if ts else None
    if suite is not None and tasks is not None:
        suite["digest"] = tasks_digest(tasks)
    return {"format": RUN_FORMAT, "config": d, "episodes": n_episodes, "suite": suite, "versions": _versions(), "git_revision": _git_revision(),
            "machine": {"cpus": os.cpu_count(), "node": platform.node()}, "api_key_set": bool(os.environ.get((cfg.model_options or {}).get("key_env") or "OPENAI_API_KEY"))}


def run_eval(cfg: EvalConfig, log=print, desk=None) -> dict:
    """Run (or resume) the evaluation ``cfg``; returns the summary. Writes everything under ``cfg.out``.

    Refuses (:class:`QuarcError`, one line) a configuration that cannot run or has options that
    would do nothing, a folder it may not write into, and a resume with other settings. A
    Ctrl-C keeps every finished episode and raises :class:`~quarc.errors.Interrupted`.
    ``desk``: where a person plays the planners that need one (:class:`quarc.planners.human.Desk`,
    made by the serving command; the episodes then run in this process).
    """
    check_config(cfg)
    check_environment()  # before the run folder is made
    ts, tasks = select_tasks(cfg)
    with folder_lock(cfg, "eval --resume" if cfg.resume else "eval"):
        return _run_eval(cfg, ts, tasks, log, desk)


@contextlib.contextmanager
def folder_lock(cfg: EvalConfig, command: str = "eval"):
    """The run folder's lock (:func:`quarc.eval.lock.run_lock`: one writer per folder) for the
    block. A folder the run may not write into is refused first, so that nothing (not even the
    lock's file) is made in it; the run checks it again once it holds the lock."""
    prepare_folder(Path(cfg.out), cfg.resume, log=lambda m: None)
    with run_lock(cfg.out, command) as path:
        yield path


def _run_eval(cfg: EvalConfig, ts, tasks, log, desk=None) -> dict:
    out = Path(cfg.out)
    results_path = out / "results.jsonl"
    keys = episode_keys(cfg, tasks)
    if prepare_folder(out, cfg.resume, log):
        rec, old = read_run_record(out)
        old_id, new_id = old.identity(), cfg.identity()
        if old_id != new_id:
            diff = [k for k in EvalConfig.identity_fields() if old_id.get(k) != new_id.get(k)]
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
    done = {EpisodeKey.of(r) for r in done_rows}
    todo = [k for k in keys if k not in done]
    write_json_atomic(out / "config.json", _config_record(cfg, len(keys), ts, tasks))
    if ts.invalid:
        write_json_atomic(out / "invalid_tasks.json", [dataclasses.asdict(i) for i in ts.invalid])
    elif (out / "invalid_tasks.json").exists():  # a resumed run whose task files were mended since
        (out / "invalid_tasks.json").unlink()
    progress = Progress(total=len(keys), done_rows=done_rows, enabled=cfg.progress, log=log)
    rows = list(done_rows)
    breaker = CircuitBreaker(cfg.stop_after_unreachable)
    try:
        with _sigterm_as_interrupt(), ResultsWriter(results_path) as writer, \
                run_marker(out, len(keys), len(done_rows), cfg.workers), _shared_pauses(cfg) as run_cfg:
            for row in execute(run_cfg, todo, stop=breaker.tripped, selected=tasks, desk=desk):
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


def check_environment() -> None:
    """Refuse a bad ``$QUARC_WORLDS`` (the pool of worlds), ``$QUARC_POOL`` (where its worlds run)
    or ``$QUARC_SLOTS`` (the gate) in one line (:class:`QuarcError`), before a run makes anything."""
    world_pool.pool_size(1)
    world_pool.worlds_in_processes(None)
    gate.slots(1)


@contextlib.contextmanager
def _shared_pauses(cfg: EvalConfig):
    """The configuration the workers run: with several local worker processes and a model behind
    a server, a 429 in one pauses the requests of all of them, so their limiters share a pause
    file (a temp file, removed after; not recorded: config.json is written before)."""
    if cfg.backend != "local" or cfg.workers <= 1 or not waits_on_server(cfg):
        yield cfg
        return
    fd, path = tempfile.mkstemp(prefix="quarc-pause-")
    os.close(fd)
    try:
        yield cfg.replace(model_options={**cfg.model_options, "pause_file": path})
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
