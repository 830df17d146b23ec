"""What a run shows while it is being written: the run's marker and each running episode's steps.

A finished episode is a line of ``results.jsonl`` and a trace file; both are written at its end.
While it runs, the worker appends each step to ``live/<episode>.jsonl`` (a header line, then one
line per step, the same objects the trace's ``steps`` will hold) and removes that file once the
trace is written. ``live/run.json`` names the process that writes the run, from its start to its
end. Neither changes a result, and resuming ignores both: a file left by a killed run is stale
(its process is gone, or the episode has a result row) and is overwritten when the episode reruns.
"""

from __future__ import annotations

import json
import os
import platform
import time
from contextlib import contextmanager
from pathlib import Path

from quarc.eval.results import file_id, write_json_atomic
from quarc.files import append_whole

LIVE_DIR = "live"
RUN_MARKER = "run.json"


class LiveEpisode:
    """Appends a running episode's steps to ``live/<episode>.jsonl`` under the run folder ``out``
    (``eid``: the episode's :attr:`quarc.eval.results.EpisodeKey.id`)."""

    def __init__(self, out: str | Path, eid: str, header: dict):
        self.path = Path(out) / LIVE_DIR / f"{file_id(eid)}.jsonl"
        self.path.parent.mkdir(parents=True, exist_ok=True)
        head = {"episode": eid, **header, "started": time.time(), "pid": os.getpid(), "host": platform.node()}
        # a rerun of a killed episode starts it afresh; each line is appended whole (or cut back)
        self._fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC | os.O_APPEND, 0o644)
        self._write(head)

    def _write(self, obj: dict) -> None:
        append_whole(self._fd, json.dumps(obj, default=str) + "\n")

    def step(self, record) -> None:
        """Record one step (a :class:`quarc.eval.episode.StepRecord`)."""
        self._write(record.to_dict())

    def close(self, remove: bool = True) -> None:
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None
        if remove:
            self.path.unlink(missing_ok=True)


@contextmanager
def run_marker(out: str | Path, total: int, done: int, workers: int):
    """``live/run.json`` for as long as the block runs: who writes the run, since when, how far it was."""
    path = Path(out) / LIVE_DIR / RUN_MARKER
    write_json_atomic(path, {"pid": os.getpid(), "host": platform.node(), "started": time.time(),
                             "total": total, "done_at_start": done, "workers": workers})
    try:
        yield path
    finally:
        path.unlink(missing_ok=True)
        try:
            path.parent.rmdir()  # only when no episode left a file there
        except OSError:
            pass


# --- reading (the web app and anything else that watches a run; never writes) ----------------
def _lines(path: Path) -> list[dict]:
    """The complete JSON lines of ``path``; a torn last line (being written) is left out."""
    try:
        data = path.read_bytes()
    except OSError:
        return []
    out = []
    for line in data.split(b"\n")[:-1]:
        try:
            obj = json.loads(line)
        except (json.JSONDecodeError, UnicodeDecodeError):
            break
        if not isinstance(obj, dict):
            break
        out.append(obj)
    return out


def process_alive(record: dict) -> bool | None:
    """Whether the process a live record names still runs: None when it ran on another host."""
    if record.get("host") != platform.node():
        return None
    pid = record.get("pid")
    if not isinstance(pid, int) or pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def read_run_marker(out: str | Path) -> dict | None:
    try:
        obj = json.loads((Path(out) / LIVE_DIR / RUN_MARKER).read_text("utf-8"))
    except (OSError, json.JSONDecodeError, UnicodeDecodeError):
        return None
    return obj if isinstance(obj, dict) else None


def read_live_episode(path: str | Path) -> tuple[dict, list[dict]] | None:
    """(header, steps so far) of one live file, or None when it is empty or not one."""
    lines = _lines(Path(path))
    if not lines or "episode" not in lines[0]:
        return None
    return lines[0], lines[1:]


def live_episodes(out: str | Path) -> list[tuple[dict, list[dict]]]:
    """Every live file of the run folder ``out``, oldest first (stale ones included: see :func:`process_alive`)."""
    folder = Path(out) / LIVE_DIR
    if not folder.is_dir():
        return []
    found = []
    for p in sorted(folder.glob("*.jsonl")):
        ep = read_live_episode(p)
        if ep is not None:
            found.append(ep)
    return sorted(found, key=lambda e: e[0].get("started", 0.0))
