"""``report.html``: the static export of a run's page in the web app, and its episode pages.

The pages are the app's own (one set of autoescaped templates, :mod:`quarc.eval.pages`), as
the app shows a finished run: every table of the report, the plots, the episode list (all of it,
in the success table's order), and beside it ``episodes/<episode>.html``, one page per episode
with its verdict, reasons and the stepper. They need no server and no network: the style sheet
and the stepper's script are inlined, the plots are inlined as images, and every other link is
relative to the run folder (the step images, videos, prompts). ``report.html`` alone carries
the tables and plots (to mail it, say); the episode pages need the run folder beside them.
"""

from __future__ import annotations

import base64
import json
from pathlib import Path

from quarc.eval import pages
from quarc.eval.pages import views
from quarc.eval.pages.redact import public_config
from quarc.eval.results import EpisodeKey, invalid_tasks
from quarc.files import write_atomic

#: The static pages' content security policy (see :func:`quarc.eval.pages.static_csp`).
CSP = pages.static_csp()


def _static(run_name: str, Markup) -> dict:
    """What the static pages put in place of the app's links: inlined assets, the policy."""
    return {"csp": CSP, "css": Markup(pages.asset("style.css")), "js": Markup(pages.asset("app.js")), "run": run_name}


def _record(out: Path, cfg) -> dict:
    """The run's config.json record (what the app reads), or one made from ``cfg`` when the
    folder has none (outputs written for rows that no run wrote)."""
    try:
        rec = json.loads((out / "config.json").read_text("utf-8"))
        if isinstance(rec, dict) and isinstance(rec.get("config"), dict):
            return rec
    except (OSError, json.JSONDecodeError, UnicodeDecodeError):
        pass
    keys = ("tasks", "planners", "model", "sim", "physics", "preset", "faults", "perturb", "paraphrases", "jitter")
    return {"config": {k: getattr(cfg, k) for k in keys if getattr(cfg, k, None) is not None}}


def _plot(out: Path, name: str) -> dict:
    """A plot inlined as data (report.html then carries it), linked to its file."""
    data = base64.b64encode((out / name).read_bytes()).decode("ascii")
    return {"name": name, "href": name, "src": f"data:image/png;base64,{data}"}


def write_report(out: Path, rows, summary: dict, cfg) -> Path:
    """Write ``report.html`` and ``episodes/<episode>.html`` of the run in ``out`` (its rows,
    its summary as :func:`quarc.eval.summary.write_outputs` made it); returns report.html's path."""
    from markupsafe import Markup  # Jinja2's (the templates' dependency), loaded only when a report is written

    out = Path(out)
    env = pages.environment()
    name = out.resolve().name or "run"
    rec = _record(out, cfg)
    config = rec["config"]
    rows = [r for r in rows if isinstance(r.get("planner"), str)]
    ok = [r for r in rows if isinstance(r.get("category"), str)]
    planners = views.planners_of(config, rows)
    total = rec.get("episodes") if isinstance(rec.get("episodes"), int) else None
    status = "finished" if total is None or len(rows) >= total else "stopped"
    static = _static(name, Markup)
    tables = views.tables(ok, planners, config, beside_paper=bool(summary.get("paper"))) if ok else {}
    plots = [_plot(out, p) for p in summary.get("plots", []) if (out / p).is_file()]
    common = {"static": static, "live": False, "play": False}
    finished = env.get_template("run_rows.html").render(
        **common, tables=tables, plots=plots, base="", invalid=invalid_tasks(out),
        episodes=views.episode_list(rows, None, False, 1, size=None))
    html = env.get_template("run.html").render(
        **common, title=name, info=views.run_info(name, config, rows, planners, status), base="", run_href="report.html",
        running=[], progress=views.progress(rows, total), finished=Markup(finished), query="",
        config_text=json.dumps(public_config(rec), indent=1, default=str))
    (out / "episodes").mkdir(exist_ok=True)
    for r in rows:
        if not isinstance(r.get("task"), str) or not isinstance(r.get("seed"), int):
            continue
        fid = EpisodeKey.of(r).fid
        write_atomic(out / "episodes" / f"{fid}.html", _episode_page(env, out, r, common, name))
    index = out / "report.html"
    write_atomic(index, html)
    return index


def _episode_page(env, out: Path, row: dict, common: dict, run_name: str) -> str:
    ctx = {**common, "base": "../", "run_href": "../report.html", "run_id": run_name, "nsteps": 0, "latest": None,
           "current_image": None, "unsolvable_from": None, "unsolvable_unknown": [], "steps": []}
    tr = _trace(out, row)
    if tr is None:
        ctx.update(tr=None, missing_task=row["task"], title=f"{row['task']} {row['planner']}",
                   missing_why=row.get("error") or f"the trace of this episode ({row.get('trace')}) is missing")
    else:
        ctx.update(views.episode_view(tr, row))
    return env.get_template("episode.html").render(**ctx)


def _trace(out: Path, row: dict) -> dict | None:
    if not isinstance(row.get("trace"), str):
        return None
    p = (out / row["trace"]).resolve()
    if not p.is_relative_to(out.resolve()):  # a row naming a file outside the run: not read
        return None
    try:
        tr = json.loads(p.read_text("utf-8"))
    except (OSError, json.JSONDecodeError, UnicodeDecodeError):
        return None
    return tr if isinstance(tr, dict) and isinstance(tr.get("steps"), list) else None
