"""``quarc tasks fetch NAME``: task files the project does not redistribute, fetched at a pinned
commit (over HTTPS from GitHub's raw files, or from a clone the user has with ``--from``) into
the folder ``--tasks NAME`` reads (:mod:`quarc.tasks.fetched`).

Every file is checked against the SHA-256 recorded for it before anything is written; one that
does not match refuses the whole fetch with one line, and nothing is written. Files are written
to a temporary name in the folder and renamed once complete, so the folder never holds a
half-written file. Files already there and matching are kept (a second fetch downloads nothing).
"""

from __future__ import annotations

import http.client
import os
import urllib.error
import urllib.request
from collections.abc import Callable
from pathlib import Path
from urllib.parse import urlsplit

from quarc.errors import QuarcError, UnknownNameError
from quarc.files import write_atomic
from quarc.tasks.fetched import MAX_FILE_BYTES, RELEASES, Release, folder, problem

#: Replaces the base URL the files are fetched from (``BASE/NAME.yaml``), like ``--base-url``.
BASE_URL_ENV = "QUARC_FETCH_BASE_URL"
_LOOPBACK = ("127.0.0.1", "localhost", "::1")


def release_named(name: str) -> Release:
    if name not in RELEASES:
        raise UnknownNameError("fetchable task source", name, RELEASES)
    return RELEASES[name]


def fetch(name: str, base_url: str | None = None, source: str | Path | None = None, timeout: float = 30.0,
          log: Callable[[str], None] = print) -> Path:
    """Fetch the files of release ``name`` into its folder; returns the folder. ``source``: a
    clone (its root or the files' folder) to copy them from instead of downloading them."""
    release = release_named(name)
    if source is not None and base_url:
        raise QuarcError("--from copies the files from a clone; --base-url names a server: give one of them")
    # the arguments are checked first, even when there is nothing to fetch
    origin = str(_clone_folder(release, Path(source))) if source is not None else _base_url(release, base_url)
    dest = folder(release)
    todo = [n for n in release.files if not _good(release, dest / n)]
    if not todo:
        log(f"{release.name}: the {len(release.files)} files are already in {dest} (checked); "
            f"--tasks {release.name} reads them")
        return dest
    if source is not None:
        got = {n: _read_local(Path(origin) / n) for n in todo}
    else:
        got = {n: _download(f"{origin}/{n}", release, timeout) for n in todo}
    for n, data in got.items():  # every file checked before any is written
        why = problem(release, n, data)
        if why:
            raise QuarcError(f"refused: {why} (from {origin}); nothing was written")
    dest.mkdir(parents=True, exist_ok=True)
    for n, data in got.items():
        write_atomic(dest / n, data, fsync=True)
    log(f"{release.name}: {len(got)} file(s) of {release.repo} at {release.commit[:7]} ({release.license}, "
        f"{release.folder}) checked and written to {dest}; --tasks {release.name} reads them")
    return dest


def _good(release: Release, path: Path) -> bool:
    try:
        return path.is_file() and path.stat().st_size <= MAX_FILE_BYTES and \
            problem(release, path.name, path.read_bytes()) is None
    except OSError:
        return False


def _clone_folder(release: Release, root: Path) -> Path:
    """The folder of ``root`` that holds the files: ``root`` itself or ``root/<release folder>``."""
    if not root.is_dir():
        raise QuarcError(f"--from {root}: no such folder (give a clone of {release.repo}, or its {release.folder})")
    candidates = [root, root / release.folder]
    for c in candidates:
        if all((c / n).is_file() for n in release.files):
            return c
    for c in candidates:
        present = [n for n in release.files if (c / n).is_file()]
        if present:
            lacking = [n for n in release.files if n not in present]
            raise QuarcError(f"--from {root}: {c} lacks {', '.join(lacking)} of {release.name}")
    raise QuarcError(f"--from {root}: none of the files of {release.name} ({', '.join(release.files)}) is in "
                     f"{root} or {root / release.folder}")


def _read_local(path: Path) -> bytes:
    try:
        if path.stat().st_size > MAX_FILE_BYTES:
            raise QuarcError(f"refused: {path} is larger than any file it could be ({MAX_FILE_BYTES} bytes); "
                             "nothing was written")
        return path.read_bytes()
    except OSError as e:
        raise QuarcError(f"cannot read {path}: {e.strerror or e}") from None


def _base_url(release: Release, given: str | None) -> str:
    base = (given or os.environ.get(BASE_URL_ENV) or release.raw_base).rstrip("/")
    parts = urlsplit(base)
    loopback = (parts.hostname or "") in _LOOPBACK
    if parts.scheme != "https" and not (parts.scheme == "http" and loopback):
        where = "--base-url" if given else (BASE_URL_ENV if os.environ.get(BASE_URL_ENV) else "the base URL")
        raise QuarcError(f"{where} {base!r}: the files are fetched over https:// (http:// only from a loopback "
                         "server, for tests)")
    return base


def _download(url: str, release: Release, timeout: float) -> bytes:
    host = urlsplit(url).netloc
    req = urllib.request.Request(url, headers={"User-Agent": "quarc-tasks-fetch"})
    try:
        with urllib.request.urlopen(req, timeout=timeout) as resp:  # noqa: S310 - scheme checked in _base_url
            data = resp.read(MAX_FILE_BYTES + 1)
    except urllib.error.HTTPError as e:
        raise QuarcError(f"{host} answered HTTP {e.code} for {url}; nothing was written") from None
    except (urllib.error.URLError, TimeoutError, ConnectionError, http.client.HTTPException, OSError) as e:
        reason = getattr(e, "reason", None) or e
        raise QuarcError(f"cannot reach {host} ({_short(reason)}): no network? '{release.fetch_command} --from CLONE' "
                         f"copies the files from a clone of {release.repo}; nothing was written") from None
    if len(data) > MAX_FILE_BYTES:
        raise QuarcError(f"refused: {url} sends more than {MAX_FILE_BYTES} bytes, more than any file of "
                         f"{release.name}; nothing was written")
    return data


def _short(reason) -> str:
    return " ".join(str(reason).split())[:200] or type(reason).__name__
