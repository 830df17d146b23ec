"""One writer per run folder: ``eval`` (new or ``--resume``), ``eval --serve``, ``play`` and
``report`` hold the folder's lock while they write it; a second process is refused in one line.

The lock is the operating system's (``flock`` on ``<run>/.quarc-lock``, held on a descriptor
open for as long as the writer runs), so it ends with the process however it ends: a kill -9
leaves the file, never the lock. The file also names its holder (pid, host, start time) for
the refusal; that text is for people, the lock is what counts. The file is never removed (a
process that removed it could race one that has just opened it). Within a process the lock is
re-entrant (``eval --serve`` holds it before its server starts, then the run takes it again).
"""

from __future__ import annotations

import contextlib
import json
import os
import platform
import threading
import time
from collections.abc import Iterator
from pathlib import Path

from quarc.errors import QuarcError

LOCK_NAME = ".quarc-lock"

_HELD: dict[str, list] = {}  # resolved folder -> [descriptor, depth]
_HELD_LOCK = threading.Lock()


class FolderInUse(QuarcError):
    """Another process writes the run folder."""


def _holder(fd: int) -> str:
    try:
        info = json.loads(os.pread(fd, 4096, 0) or b"{}")
    except (OSError, ValueError):
        info = {}
    if not isinstance(info, dict) or not info.get("pid"):
        return "another quarc process"
    since = time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(info["started"])) if isinstance(
        info.get("started"), (int, float)) else "?"
    return f"another quarc process (pid {info['pid']} on {info.get('host', '?')}, {info.get('command', 'a run')} " \
           f"since {since})"


@contextlib.contextmanager
def run_lock(folder: str | Path, command: str = "eval") -> Iterator[Path]:
    """Hold the lock of the run folder ``folder`` (made when missing) for the block;
    :class:`FolderInUse` at once when another process holds it."""
    import fcntl  # POSIX; quarc runs on Linux and macOS

    out = Path(folder)
    if out.exists() and not out.is_dir():
        raise QuarcError(f"--out {out} is a file, not a folder")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise QuarcError(f"cannot write into --out {out}: {e.strerror or e}") from None
    key = str(out.resolve())
    with _HELD_LOCK:
        if key in _HELD:
            _HELD[key][1] += 1
            held = True
        else:
            held = False
    if held:
        try:
            yield out / LOCK_NAME
        finally:
            _release(key)
        return
    path = out / LOCK_NAME
    try:
        fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
    except OSError as e:
        raise QuarcError(f"cannot write into --out {out}: {e.strerror or e}") from None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        who = _holder(fd)
        os.close(fd)
        raise FolderInUse(f"{out} is in use by {who}: a run folder has one writer at a time; wait for it to "
                          "end, or choose another --out") from None
    except OSError as e:
        os.close(fd)
        raise QuarcError(f"cannot lock {path}: {e.strerror or e}") from None
    try:  # who holds it: one write, for the refusal's text only
        info = json.dumps({"pid": os.getpid(), "host": platform.node(), "started": time.time(), "command": command})
        data = info.encode()
        os.pwrite(fd, data, 0)
        os.ftruncate(fd, len(data))  # (not to 0 first: ext4 would flush the file at close)
    except OSError:
        pass  # a full disk: the lock holds all the same
    with _HELD_LOCK:
        _HELD[key] = [fd, 1]
    try:
        yield path
    finally:
        _release(key)


def _release(key: str) -> None:
    with _HELD_LOCK:
        entry = _HELD[key]
        entry[1] -= 1
        if entry[1]:
            return
        del _HELD[key]
    os.close(entry[0])  # closing the descriptor ends the lock
