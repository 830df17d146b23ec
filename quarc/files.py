"""Every file quarc writes is written whole or not at all, and holds no secret it knows.

- :func:`write_atomic` (and :func:`write_json`, :func:`open_atomic` for a writer that streams):
  the data goes to a temporary file in the same folder (``.<name>.<random>.tmp``), which replaces
  the target (``os.replace``) only once it is complete. A failed write (``File too large`` under
  ``ulimit -f``, a full disk, a kill) leaves the old file or none, never a cut one, and removes
  its temporary file when it can (a kill -9 may leave one: :func:`is_scratch` names them, and
  run folders ignore them).
- :func:`append_whole`: a line (or lines) appended to a JSON Lines file in one ``write`` on an
  ``O_APPEND`` descriptor; a short or failed write is cut back to where it started.
- :func:`write_content_addressed`: a file named by a digest of its content is trusted only when
  its bytes are those of its name; otherwise (cut by an earlier failed write, edited) it is
  written again.
- Text passes :func:`quarc.secrets.scrub_known` first: a secret that reached a writer by a path
  nobody redacted is written as ``***``.
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import IO

from quarc.secrets import scrub_known

_UMASK = os.umask(0o022)
os.umask(_UMASK)
#: What a new file's mode is (as ``open`` makes it): ``mkstemp`` alone would make it private.
FILE_MODE = 0o666 & ~_UMASK
_TMP_SUFFIX = ".tmp"


def is_scratch(name: str) -> bool:
    """Whether ``name`` is a temporary file of :func:`write_atomic` (left only by a kill -9)."""
    return name.startswith(".") and name.endswith(_TMP_SUFFIX) and name.count(".") >= 3


def _guard(data: str | bytes) -> bytes:
    if isinstance(data, str):
        return scrub_known(data).encode("utf-8")
    return bytes(data)


@contextlib.contextmanager
def open_atomic(path: str | Path, mode: str = "w", fsync: bool = False) -> Iterator[IO]:
    """A file to write ``path`` through: it becomes ``path`` when the block ends without an
    exception, and is removed otherwise. Text written through it is scrubbed of known secrets."""
    if mode not in ("w", "wb"):
        raise ValueError(f"open_atomic writes a whole file ('w' or 'wb'), not mode {mode!r}")
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=_TMP_SUFFIX, dir=p.parent)
    try:
        os.fchmod(fd, FILE_MODE)
        with os.fdopen(fd, "wb") as raw:
            f = _ScrubbingText(raw) if mode == "w" else raw
            yield f
            raw.flush()
            if fsync:
                os.fsync(raw.fileno())
        os.replace(tmp, p)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


class _ScrubbingText:
    """The text side of :func:`open_atomic`: UTF-8, every string scrubbed of known secrets."""

    def __init__(self, raw):
        self._raw = raw

    def write(self, s: str) -> int:
        self._raw.write(_guard(s))
        return len(s)

    def writelines(self, lines) -> None:
        for s in lines:
            self.write(s)

    def flush(self) -> None:
        self._raw.flush()


def write_atomic(path: str | Path, data: str | bytes, fsync: bool = False) -> Path:
    """Write ``data`` (text as UTF-8) to ``path`` whole or not at all (see the module doc)."""
    p = Path(path)
    blob = _guard(data)
    with open_atomic(p, "wb", fsync=fsync) as f:
        f.write(blob)
    return p


def write_json(path: str | Path, obj, indent: int | None = 1) -> Path:
    return write_atomic(path, json.dumps(obj, indent=indent, default=str))


def write_content_addressed(path: str | Path, data: str | bytes) -> bool:
    """``path`` holds exactly ``data`` afterwards; it is written (atomically) unless it already
    did. Returns whether it was written. For files named by a digest of their content, which a
    resumed run reuses: one cut by a failed write is never trusted."""
    p = Path(path)
    blob = _guard(data)
    try:
        if p.stat().st_size == len(blob) and p.read_bytes() == blob:
            return False
    except OSError:
        pass
    write_atomic(p, blob)
    return True


def append_whole(fd: int, data: str | bytes) -> None:
    """Append ``data`` to the ``O_APPEND`` descriptor ``fd`` in one write; a write that fails or
    is short (a full disk, ``ulimit -f``) is cut back to the size before it, then raised."""
    blob = _guard(data)
    start = os.fstat(fd).st_size
    view = memoryview(blob)
    try:
        while view:
            n = os.write(fd, view)
            if n <= 0:
                raise OSError(errno.EIO, "nothing was written")
            view = view[n:]
    except BaseException:
        with contextlib.suppress(OSError):
            os.ftruncate(fd, start)
        raise
