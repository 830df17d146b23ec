"""The results stream: ``results.jsonl``, one line per finished episode, safe against kills.

Lines are appended with one ``write`` on an ``O_APPEND`` descriptor and fsynced, so a kill leaves
at most one torn last line; :func:`read_results` drops it (and truncates the file when asked),
so that a resumed run appends after the last complete line.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

#: Keys every result line has.
RESULT_KEYS = ("task", "category", "planner", "model", "seed", "success", "reasons", "steps", "model_calls",
               "tokens", "cost_usd", "wall_s", "trace")
#: Keys that vary between identical runs (timings); ignored when comparing runs.
VOLATILE_KEYS = ("wall_s", "cached_calls")


def episode_id(planner: str, task: str, seed: int) -> str:
    return f"{planner}/{task}/{seed}"


def file_id(eid: str) -> str:
    return eid.replace("/", "__")


def read_results(path: str | Path, repair: bool = False) -> list[dict]:
    """Every complete line of ``path``; with ``repair`` a torn or garbled tail is cut off."""
    p = Path(path)
    if not p.exists():
        return []
    data = p.read_bytes()
    rows: list[dict] = []
    good_end = start = 0
    while True:
        nl = data.find(b"\n", start)
        if nl == -1:  # what follows the last newline is a torn write (or nothing)
            break
        line, start = data[start:nl], nl + 1
        if line.strip():
            try:
                row = json.loads(line)
            except (json.JSONDecodeError, UnicodeDecodeError):
                break
            if not isinstance(row, dict) or "task" not in row:
                break
            rows.append(row)
        good_end = start
    if repair and good_end < len(data):
        with p.open("r+b") as f:
            f.truncate(good_end)
    return rows


class ResultsWriter:
    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._fd = os.open(self.path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)

    def write(self, row: dict) -> None:
        line = (json.dumps(row, sort_keys=False) + "\n").encode("utf-8")
        os.write(self._fd, line)
        os.fsync(self._fd)

    def close(self) -> None:
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def write_json_atomic(path: str | Path, obj) -> None:
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    tmp = p.with_name(p.name + f".tmp{os.getpid()}")
    tmp.write_text(json.dumps(obj, indent=1, default=str))
    os.replace(tmp, p)
