"""Run folders as the app sees them: found under a folder, read (never written), live or finished.

Everything is read fresh on each request through the eval readers (``results.jsonl`` with
:func:`quarc.eval.results.read_results`, the live files with :mod:`quarc.eval.live`), so a run
that ``quarc eval`` is writing shows its new episodes and steps on the next poll.
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import quote

from quarc.apps.web.guard import inside
from quarc.eval.pages.redact import public_config
from quarc.eval.live import LIVE_DIR, live_episodes, process_alive, read_live_episode, read_run_marker
from quarc.eval.results import EpisodeKey, file_id, read_results
from quarc.eval.rows import score

MAX_DEPTH = 4


#: results.jsonl -> ((size, mtime), rows): a page polled every second re-reads a file only when it changed.
_ROWS: dict[Path, tuple[tuple[int, int], list[dict]]] = {}


def _results(folder: Path) -> tuple[tuple[int, int] | None, list[dict]]:
    """The rows of ``folder/results.jsonl`` and the (size, mtime) they were read at."""
    p = folder / "results.jsonl"
    try:
        st = p.stat()
    except OSError:
        return None, []
    key = (st.st_size, st.st_mtime_ns)
    hit = _ROWS.get(p)
    if hit is not None and hit[0] == key:
        return key, hit[1]
    rows = read_results(p)  # read only: a torn tail is skipped, never cut
    _ROWS[p] = (key, rows)
    return key, rows


def _record(folder: Path) -> dict | None:
    try:
        rec = json.loads((folder / "config.json").read_text("utf-8"))
    except (OSError, json.JSONDecodeError, UnicodeDecodeError):
        return None
    return rec if isinstance(rec, dict) and isinstance(rec.get("config"), dict) else None


def discover(root: str | Path) -> dict[str, Path]:
    """Run id -> folder for every run under ``root`` (``root`` itself when it is a run).

    A run is a folder whose ``config.json`` has a ``config`` object. Ids are paths relative to
    ``root`` (``root``'s own name when it is the run); symbolic links and hidden folders are not
    followed, the search does not go into a run, and it stops ``MAX_DEPTH`` folders down.
    """
    base = Path(root)
    if not base.is_dir():
        return {}
    if _record(base) is not None:
        return {base.resolve().name or "run": base}
    found: dict[str, Path] = {}
    for here, dirs, files in os.walk(base, followlinks=False):
        d = Path(here)
        rel = d.relative_to(base)
        if rel.parts and "config.json" in files and _record(d) is not None:
            found[rel.as_posix()] = d
            dirs[:] = []
            continue
        depth = len(rel.parts)
        dirs[:] = sorted(x for x in dirs if not x.startswith(".") and depth < MAX_DEPTH)
    return dict(sorted(found.items()))


def run_url(rid: str) -> str:
    """The URL path of a run's page (its files lie below it)."""
    return "/runs/" + "/".join(quote(part) for part in rid.split("/")) + "/"


def resolve(runs: dict[str, Path], path: str) -> tuple[str, str] | None:
    """Split a URL path below ``/runs/`` into (run id, the rest), taking the longest run id."""
    for rid in sorted(runs, key=len, reverse=True):
        if path == rid or path.startswith(rid + "/"):
            return rid, path[len(rid) + 1:]
    return None


@dataclass
class LiveView:
    header: dict
    steps: list[dict]
    alive: bool | None  # None: written on another host

    @property
    def episode(self) -> str:
        return self.header["episode"]

    @property
    def fid(self) -> str:
        return file_id(self.episode)


class Run:
    """One run folder, read once when built (build a new one to see what changed)."""

    def __init__(self, rid: str, path: Path):
        self.id = rid
        self.path = Path(path)
        self.record = _record(self.path) or {"config": {}}
        self.version, self.rows = _results(self.path)  # shared between views: never modified
        self.marker = read_run_marker(self.path)
        self.writer_alive = process_alive(self.marker) if self.marker else False
        done = {EpisodeKey.of(r).id for r in self.rows if _is_row(r)}
        self.live: list[LiveView] = []
        for head, steps in live_episodes(self.path):
            alive = process_alive(head)
            if head["episode"] not in done and alive is not False:
                self.live.append(LiveView(head, steps, alive))

    # --- what it is ----------------------------------------------------------------------
    @property
    def config(self) -> dict:
        return self.record.get("config") or {}

    def public_record(self) -> dict:
        return public_config(self.record)

    @property
    def compared_to_paper(self) -> bool:
        """Whether ``quarc report --compare-paper`` (or ``--preset paper``) put the run beside the paper."""
        try:
            summary = json.loads((self.path / "summary.json").read_text("utf-8"))
        except (OSError, json.JSONDecodeError, UnicodeDecodeError):
            return False
        return isinstance(summary, dict) and bool(summary.get("paper"))

    @property
    def outputs_pending(self) -> bool:
        """Whether a run that has just finished is still writing its summary, plots and report
        (``quarc eval`` writes them after its last row): its page keeps polling until they are
        there. A run whose last row is older than a minute is not waited for."""
        if self.status != "finished":
            return False
        try:
            rows_at = (self.path / "results.jsonl").stat().st_mtime
        except OSError:
            return False
        try:
            report_at = (self.path / "report.html").stat().st_mtime
        except OSError:
            report_at = 0.0
        return report_at < rows_at and time.time() - rows_at < 60.0

    @property
    def total(self) -> int | None:
        n = self.record.get("episodes")
        return n if isinstance(n, int) else None

    @property
    def planners(self) -> list[str]:
        named = [p for p in self.config.get("planners") or [] if isinstance(p, str)]
        return named + sorted({r["planner"] for r in self.rows if _is_row(r)} - set(named))

    @property
    def status(self) -> str:
        """``running``, ``finished``, ``stopped`` (killed or interrupted: ``--resume`` continues it)."""
        if self.marker and self.writer_alive is not False:
            return "running"
        if self.total is not None and len(self.rows) >= self.total:
            return "finished"
        return "stopped"

    def progress(self, now: float | None = None) -> dict:
        now = time.time() if now is None else now
        done, total = len(self.rows), self.total
        sc = score(self.rows)  # errors apart: they are no failures and no score (as table.md counts)
        out = {"done": done, "total": total, "left": None if total is None else max(0, total - done),
               "success": sc["success"], "scored": sc["scored"], "errors": sc["errors"], "rate": sc["rate"],
               "elapsed_s": None, "eta_s": None, "running": len(self.live)}
        if self.status == "running" and self.marker:
            elapsed = max(0.0, now - float(self.marker.get("started", now)))
            new = done - int(self.marker.get("done_at_start", 0))
            out["elapsed_s"] = round(elapsed, 1)
            if new > 0 and out["left"] is not None:
                out["eta_s"] = round(elapsed / new * out["left"], 1)
        return out

    # --- episodes ------------------------------------------------------------------------
    def sorted_rows(self) -> list[dict]:
        return sorted((r for r in self.rows if _is_row(r)),
                      key=lambda r: (str(r["planner"]), str(r.get("category")), str(r["task"]), r["seed"]))

    def row(self, fid: str) -> dict | None:
        for r in self.rows:
            if _is_row(r) and EpisodeKey.of(r).fid == fid:
                return r
        return None

    def trace(self, row: dict) -> dict | None:
        """The trace a row names, read only when it lies inside the run folder."""
        p = inside(self.path, row["trace"]) if isinstance(row.get("trace"), str) else None
        if p is None:
            return None
        try:
            tr = json.loads(p.read_text("utf-8"))
        except (OSError, json.JSONDecodeError, UnicodeDecodeError):
            return None
        return tr if isinstance(tr, dict) and isinstance(tr.get("steps"), list) else None

    def live_episode(self, fid: str) -> LiveView | None:
        if "/" in fid or fid.startswith("."):
            return None
        for lv in self.live:
            if lv.fid == fid:
                return lv
        got = read_live_episode(self.path / LIVE_DIR / f"{fid}.jsonl")
        if got is None:
            return None
        alive = process_alive(got[0])
        return LiveView(got[0], got[1], alive) if alive is not False and self.row(fid) is None else None

    def live_trace(self, lv: LiveView) -> dict:
        """A partial trace of a running episode: its header and steps so far; no verdict, no reference answer
        (a person may be playing the task)."""
        h = lv.header
        return {"episode": lv.episode, "task": h.get("task", ""), "category": h.get("category", ""),
                "instruction": h.get("instruction", ""), "objects": h.get("objects") or [],
                "reference": None, "planner": h.get("planner", ""), "model": None,
                "seed": h.get("seed"), "verdict": None, "steps": lv.steps}

    def current_image(self, lv: LiveView) -> str | None:
        """The newest observation image of a running episode (the one its next decision sees)."""
        folder = self.path / "images" / lv.fid
        started = float(lv.header.get("started", 0.0)) - 1.0  # images a killed attempt left are older
        try:
            names = sorted(p.name for p in folder.glob("step_*.png") if p.stat().st_mtime >= started)
        except OSError:
            return None
        return f"images/{lv.fid}/{names[-1]}" if names else None


def _is_row(r: dict) -> bool:
    return isinstance(r.get("planner"), str) and isinstance(r.get("task"), str) and isinstance(r.get("seed"), int)


def load(root: str | Path) -> dict[str, Run]:
    return {rid: Run(rid, p) for rid, p in discover(root).items()}

