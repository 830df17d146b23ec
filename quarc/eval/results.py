"""The results stream: ``results.jsonl``, one line per finished episode, safe against kills.

Lines are appended with one ``write`` on an ``O_APPEND`` descriptor and fsynced
(:func:`quarc.files.append_whole`: a write that fails or is short, under ``ulimit -f`` or on a
full disk, is cut back), so a kill leaves at most one torn last line. Every line is validated as an eval row (:mod:`quarc.eval.rows`) when
it is written and when it is read. Reading skips nothing silently (:func:`read_results`):

- a line that is not a valid row (torn by a kill, garbled, edited by hand) is *set aside*: it
  does not count, it never hides the valid rows after it, and with ``repair`` it is moved to
  ``results.corrupt.jsonl`` (with its line number and the reason) so that the run folder holds
  only valid rows and nothing is lost;
- a second row for the same episode (task, planner, model, seed; a run has one model, so rows
  that differ only in the model are the same episode) counts once: the first is kept; with
  ``repair`` the others are moved aside too;
- given the run's episodes (``expected``), a row for an episode the run does not hold (another
  task, planner or seed, pasted from another run) or made with another model is set aside too:
  it would change the score of a run that never ran it;
- every such line is reported (:attr:`Results.warnings`), by ``--resume`` and by ``report``.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple
from urllib.parse import quote

from quarc.eval.rows import REQUIRED, parse_row, row_line
from quarc.files import append_whole, write_atomic, write_json

#: Keys every result line has.
RESULT_KEYS = REQUIRED["eval"]
#: Keys that vary between identical runs (timings); ignored when comparing runs.
VOLATILE_KEYS = ("wall_s", "cached_calls")
CORRUPT_NAME = "results.corrupt.jsonl"


class EpisodeKey(NamedTuple):
    """Which episode: a planner on a task with a seed (a run has one model). Its string form
    :attr:`id` (``planner/task/seed``) names the episode's files (:func:`file_id`)."""

    planner: str
    task: str
    seed: int

    @property
    def id(self) -> str:
        return f"{self.planner}/{self.task}/{self.seed}"

    @property
    def fid(self) -> str:
        """The episode's file name (without suffix): :func:`file_id` of :attr:`id`."""
        return file_id(self.id)

    @classmethod
    def of(cls, row: dict) -> EpisodeKey:
        """The episode of a result row."""
        return cls(row["planner"], row["task"], row["seed"])


def episode_keys(planners: Iterable[str], tasks, seeds: Iterable[int]) -> list[EpisodeKey]:
    """The episodes of a run, in the order they are scheduled: planner by planner, seed by
    seed, task by task."""
    seeds = list(seeds)
    return [EpisodeKey(p, t.id, s) for p in planners for s in seeds for t in tasks]


def expected_rows(keys: Iterable[EpisodeKey], model_of: Callable[[str], str | None]) -> dict[EpisodeKey, str | None]:
    """The episodes of a run as :func:`read_results` checks rows against them: each key and the
    model name its row carries (``model_of(planner)``; None: a model-free planner)."""
    return {k: model_of(k.planner) for k in keys}


#: A part of an episode id kept as it is in its file name: letters, digits, ``.``, ``-`` and single
#: inner ``_`` (``general_easy``), starting with a letter or digit (no ``.``/``..``, no hidden file).
_PART = r"[A-Za-z0-9](?:[A-Za-z0-9.-]|_(?!_))*(?<!_)"
_PLAIN = re.compile(f"{_PART}(?:/{_PART})*")
#: File names stay well within the 255 bytes of most file systems (with ``.json``, ``.mp4`` ...).
_MAX_NAME = 200


def file_id(eid: str) -> str:
    """The file name (without suffix) of an episode id, one-to-one and safe anywhere a file
    name, a URL path segment or an HTML attribute goes (still to be quoted for a URL).

    An id whose parts are plain (:data:`_PLAIN`) joins them with ``__``:
    ``oracle/general_easy/1/0`` -> ``oracle__general_easy__1__0``, as runs have always named
    them; no plain part holds ``__`` or starts or ends with ``_``, so the parts can be told apart
    again. Any other id is percent-encoded whole (every byte outside letters, digits and ``-``:
    ``/``, ``.``, ``_`` and ``%`` included), which always yields a ``%`` that no plain name holds:
    ``oracle/x/"><img src=x>/0`` -> ``oracle%2Fx%2F%22%3E%3Cimg%20src%3Dx%3E%2F0``. A name longer
    than 200 characters is cut and ends with ``%_`` (which no percent-encoding writes) and 16 hex
    digits of the id's SHA-256.
    """
    if _PLAIN.fullmatch(eid):
        name = eid.replace("/", "__")
    else:  # quote() leaves "_.-~" as they are: those are encoded too
        name = quote(eid, safe="", errors="surrogatepass").replace("_", "%5F").replace(".", "%2E").replace(
            "~", "%7E") or "%"
    if len(name) > _MAX_NAME:
        name = name[: _MAX_NAME - 18] + "%_" + hashlib.sha256(eid.encode("utf-8", "surrogatepass")).hexdigest()[:16]
    return name


@dataclass(frozen=True)
class SetAside:
    line: int  # 1-based line number in results.jsonl
    reason: str
    text: str  # the line as it was (decoded with replacement characters)


class Results(list):
    """The valid rows of a results file (a list of dicts), and the lines that were set aside."""

    def __init__(self, rows=(), aside: list[SetAside] | None = None, path: Path | None = None):
        super().__init__(rows)
        self.aside = list(aside or [])
        self.path = path

    @property
    def warnings(self) -> list[str]:
        """One line per line set aside, naming its line number."""
        return [f"{self.path}:{a.line}: {a.reason}; not counted" for a in self.aside]


def _foreign(row: dict, expected: dict[EpisodeKey, str | None]) -> str | None:
    """Why ``row`` is no episode of the run whose episodes are ``expected`` (key -> model), or None."""
    k = EpisodeKey.of(row)
    if k not in expected:
        return f"a row for {k.planner}/{k.task} seed {k.seed}, which is not an episode of this run"
    model = expected[k]
    if row.get("model") is not None and row.get("model") != model:  # null: a run from before models were recorded
        return f"a row for {k.planner}/{k.task} seed {k.seed} made with model {row.get('model')!r}, not this run's {model!r}"
    return None


def read_results(path: str | Path, repair: bool = False, expected: dict[EpisodeKey, str | None] | None = None) -> Results:
    """Every valid row of ``path``, each episode once; the rest set aside (see the module doc).

    ``expected``: the run's episodes, :class:`EpisodeKey` -> model name (None for a
    model-free planner; :func:`expected_rows`); rows of other episodes or models are set aside. With ``repair`` the
    file is rewritten to hold exactly the returned rows, and what was set aside is appended to
    ``results.corrupt.jsonl`` beside it.
    """
    p = Path(path)
    if not p.exists():
        return Results(path=p)
    data = p.read_bytes()
    rows: list[dict] = []
    aside: list[SetAside] = []
    first: dict[EpisodeKey, int] = {}  # a run has one model: a second row with another is the same episode
    lines = data.split(b"\n")
    torn = lines.pop() if lines else b""  # what follows the last newline: a torn write, or nothing
    for n, raw in enumerate(lines, 1):
        if not raw.strip():
            continue
        try:
            row = parse_row(raw, "eval")
        except ValueError as e:
            aside.append(SetAside(n, f"not a valid result row ({e})", raw.decode("utf-8", "replace")))
            continue
        why = _foreign(row, expected) if expected is not None else None
        if why:
            aside.append(SetAside(n, why, raw.decode("utf-8", "replace")))
            continue
        k = EpisodeKey.of(row)
        if k in first:
            aside.append(SetAside(n, f"a second row for the episode {k.planner}/{k.task} seed {k.seed} "
                                     f"(model {row.get('model')}); the row of line {first[k]} counts",
                                  raw.decode("utf-8", "replace")))
            continue
        first[k] = n
        rows.append(row)
    if torn.strip():
        aside.append(SetAside(len(lines) + 1, "a torn last line (the run was killed while writing it)",
                              torn.decode("utf-8", "replace")))
    out = Results(rows, aside, p)
    if repair and (aside or torn):
        _set_aside(p, out)
    return out


def _set_aside(p: Path, res: Results) -> None:
    """Move what was set aside to ``results.corrupt.jsonl`` (first), then rewrite ``p`` with the
    valid rows only (atomically): a kill in between loses nothing."""
    if res.aside:
        fd = os.open(p.parent / CORRUPT_NAME, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
        try:
            append_whole(fd, "".join(json.dumps({"line": a.line, "reason": a.reason, "text": a.text}) + "\n"
                                     for a in res.aside))
            os.fsync(fd)
        finally:
            os.close(fd)
    write_atomic(p, "".join(row_line(r, "eval") for r in res), fsync=True)


class ResultsWriter:
    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._fd = os.open(self.path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)

    def write(self, row: dict) -> None:
        append_whole(self._fd, row_line(row, "eval"))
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
    """``obj`` as JSON in ``path``, whole or not at all (:func:`quarc.files.write_json`)."""
    write_json(path, obj)


def invalid_tasks(out: Path) -> list[dict]:
    """The tasks of the run's source that could not be used (``invalid_tasks.json``), each with
    its ``id`` and ``error``; they are not run and not scored."""
    p = Path(out) / "invalid_tasks.json"
    try:
        items = json.loads(p.read_text("utf-8"))
    except (OSError, ValueError):
        return []
    return [i for i in items if isinstance(i, dict)] if isinstance(items, list) else []
