"""A static HTML report of a run: the table, plots, and one page per episode.

Pages are plain HTML with relative links (open ``report.html`` from disk or serve the folder).
Each episode page shows the observation image at each step, the prompts and raw answers, votes,
discrepancy resolution, affordance feedback, the executed skills with their effects, the
verdict with its reasons, and the episode's video when one was recorded.
"""

from __future__ import annotations

import base64
import hashlib
import json
from html import escape
from pathlib import Path
from urllib.parse import quote

from quarc.eval import efficiency as F, paper
from quarc.eval.results import EpisodeKey, invalid_tasks
from quarc.eval.rows import outcome
from quarc.eval.variant_scores import html as variants_html
from quarc.eval.table import constraint_order
from quarc.tasks.model import TABLE_ORDER
from quarc.files import write_atomic

_CSS = """
body{font-family:system-ui,sans-serif;margin:1.5em;max-width:1200px;color:#222}
table{border-collapse:collapse;margin:.5em 0}td,th{border:1px solid #ccc;padding:.25em .5em;text-align:left;font-size:.9em}
th{background:#f3f3f3}.ok{color:#11772b;font-weight:600}.fail{color:#b00020;font-weight:600}
.error{color:#8a5a00;font-weight:600}
.step{border:1px solid #ddd;border-radius:6px;padding:.6em;margin:.8em 0;display:flex;gap:1em}
.step img{width:480px;height:auto;border:1px solid #ccc}.meta{flex:1;min-width:0}
pre{white-space:pre-wrap;background:#f7f7f7;padding:.5em;font-size:.8em;max-height:30em;overflow:auto}
.infeasible{background:#fff2f2}.tag{display:inline-block;padding:0 .4em;border-radius:4px;background:#eee;margin-right:.3em}
"""
_SCRIPT = """<script>
window.addEventListener('load',function(){var im=[].slice.call(document.images);
document.body.dataset.imagesTotal=im.length;
document.body.dataset.imagesLoaded=im.filter(function(i){return i.complete&&i.naturalWidth>0}).length;});
</script>"""


_SCRIPT_HASH = base64.b64encode(hashlib.sha256(_SCRIPT[len("<script>"):-len("</script>")].encode()).digest()).decode()
#: The pages' content security policy (a meta tag: the pages are opened from disk): as the web
#: app's, nothing from elsewhere, and no script but the page's own one (by its hash), so that no
#: markup a task, planner or model name might smuggle in could run.
CSP = ("default-src 'none'; img-src 'self'; media-src 'self'; style-src 'unsafe-inline'; "
       f"script-src 'sha256-{_SCRIPT_HASH}'; base-uri 'none'; form-action 'none'")


def _page(title: str, body: str) -> str:
    return (f"<!doctype html><html lang=en><head><meta charset=utf-8>"
            f"<meta http-equiv=\"Content-Security-Policy\" content=\"{escape(CSP)}\"><title>{escape(title)}</title>"
            f"<style>{_CSS}</style></head><body>{body}{_SCRIPT}</body></html>\n")


def href(path: str) -> str:
    """A relative path of the run folder as an attribute value: URL-quoted (a ``%`` of a file
    name is ``%25``, ``?`` and ``#`` stay in the path), then HTML-escaped."""
    return escape(quote(path), quote=True)


def _verdict(kind: str) -> str:
    """A verdict (:func:`quarc.eval.rows.outcome`): an error is shown as one, never as a failure."""
    cls = {"success": "ok", "failure": "fail", "error": "error"}[kind]
    return f'<span class="{cls}">{kind}</span>'


def table_html(table: dict) -> str:
    planners = list(table)
    cats = [c.title for c in TABLE_ORDER] + ["Average"]
    head = "<tr><th>category</th>" + "".join(f"<th>{escape(p)}</th>" for p in planners) + "</tr>"
    rows = []
    for c in cats:
        cells = []
        for p in planners:
            cells.append(_cell(table[p].get(c)))
        rows.append(f"<tr><th>{escape(c)}</th>{''.join(cells)}</tr>")
    return f'<table id="results-table">{head}{"".join(rows)}</table>'


def constraint_html(table: dict) -> str:
    """The success table by constraint (:func:`quarc.eval.table.constraint_table`)."""
    planners = list(table)
    head = "<tr><th>constraint</th>" + "".join(f"<th>{escape(p)}</th>" for p in planners) + "</tr>"
    rows = [f"<tr><th>{escape(c)}</th>{''.join(_cell(table[p].get(c)) for p in planners)}</tr>"
            for c in constraint_order(table)]
    return f'<table id="constraints-table">{head}{"".join(rows)}</table>'


def robustness_html(summary: dict) -> str:
    """The recovery rate under faults (``recovery-table``) and success with and without a
    perturbed object list (``perturbation-table``), for runs that had them."""
    html = ""
    rec = summary.get("recovery")
    if rec:
        html += ("<h2>Recovery rate under injected faults (%)</h2><p>Episodes in which at least one fault struck "
                 "that still succeeded.</p>" + table_html(rec).replace('id="results-table"', 'id="recovery-table"'))
    pert = summary.get("perturbation")
    if pert:
        planners = list(pert)
        head = "<tr><th>object list</th>" + "".join(f"<th>{escape(p)}</th>" for p in planners) + "</tr>"
        rows = [f"<tr><th>{c}</th>{''.join(_cell(pert[p].get(c)) for p in planners)}</tr>" for c in ("clean", "perturbed")]
        html += f'<h2>Perception perturbations</h2><table id="perturbation-table">{head}{"".join(rows)}</table>'
    return html


def _cell(v: dict | None) -> str:
    """A success rate, with the episodes that ended in errors apart (they are no score)."""
    if not v or (not v["episodes"] and not v.get("errors")):
        return "<td>-</td>"
    text = f"{v['rate']:.1f}% <small>({v['success']}/{v['episodes']})</small>" if v["episodes"] else "<small>0/0</small>"
    e = v.get("errors") or 0
    if e:
        text += f' <small class="fail">({e} error{"s" if e != 1 else ""})</small>'
    return f"<td>{text}</td>"


def write_report(out: Path, rows, summary: dict, cfg) -> Path:
    out = Path(out)
    (out / "episodes").mkdir(exist_ok=True)
    items = []
    for r in sorted(rows, key=lambda r: (r["planner"], r["category"], r["task"], r["seed"])):
        page = f"episodes/{EpisodeKey.of(r).fid}.html"
        _write_episode(out, r, out / page)
        reasons = "; ".join(r.get("reasons") or [])
        items.append(f"<tr><td><a href=\"{href(page)}\">{escape(r['task'])}</a></td><td>{escape(r['category'])}</td>"
                     f"<td>{escape(r['planner'])}</td><td>{_e(r['seed'])}</td><td>{_verdict(outcome(r))}</td>"
                     f"<td>{_e(r['steps'])}/{_e(r.get('reference_steps', ''))}</td><td>{_e(r['model_calls'])}</td>"
                     f"<td>{escape(reasons)}</td></tr>")
    plots = "".join(f'<img src="{href(p)}" alt="{escape(p)}" style="max-width:48%">' for p in summary.get("plots", []))
    per = summary.get("planners", {})
    per_rows = "".join(
        f"<tr><td>{escape(p)}</td><td>{v['success']}/{v.get('scored', v['episodes'])}</td><td>{v['model_calls']}</td>"
        f"<td>{v['calls_per_step']}</td><td>{v['tokens']}</td><td>{_cost(v['cost_usd'])}</td>"
        f"<td>{v['discrepancies']}</td><td>{v['replans']}</td><td>{v['errors']}</td></tr>" for p, v in per.items())
    body = (
        f"<h1>QuARC evaluation</h1><p>tasks <b>{escape(str(cfg.tasks))}</b>, "
        f"model <b>{escape(str(cfg.model)) if any(r.get('model') for r in rows) else 'none (model-free planners)'}</b>, "
        f"world <b>{escape(cfg.sim)}</b>{' (' + escape(cfg.physics) + ')' if cfg.sim == 'mujoco' else ''}, "
        f"{summary['episodes']} episodes</p>"
        f"{_invalid_html(out)}"
        f"<h2>Success rate (%)</h2>{table_html(summary['table'])}"
        + (paper.html(summary["paper"], paper.where(cfg.tasks, cfg.sim, cfg.physics)) if summary.get("paper") else "")
        + (f"<h2>By constraint</h2><p>A task counts in every constraint it carries.</p>"
           f"{constraint_html(summary['constraints'])}" if summary.get("constraints") else "")
        + robustness_html(summary)
        + F.efficiency_html(summary.get("efficiency") or {}) + F.unsolvable_html(summary.get("unsolvable") or [])
        + (variants_html(summary["variants"]["planners"], summary["variants"]["k"]) if summary.get("variants") else "") +
        "<h2>Planners</h2><table><tr><th>planner</th><th>success</th><th>model calls</th><th>calls/step</th>"
        f"<th>tokens</th><th>cost</th><th>discrepancies</th><th>replans</th><th>errors</th></tr>{per_rows}</table>"
        f"<div>{plots}</div>"
        '<h2>Episodes</h2><table id="episodes"><tr><th>task</th><th>category</th><th>planner</th><th>seed</th>'
        f"<th>verdict</th><th>steps/ref</th><th>model calls</th><th>reasons</th></tr>{''.join(items)}</table>"
    )
    index = out / "report.html"
    write_atomic(index, _page("QuARC evaluation", body))
    return index


def _invalid_html(out: Path) -> str:

    items = invalid_tasks(out)
    if not items:
        return ""
    lis = "".join(f"<li><b>{escape(str(i.get('id')))}</b> {escape(str(i.get('source') or ''))}: "
                  f"{escape(str(i.get('error')))}</li>" for i in items)
    return (f'<div id="invalid-tasks"><p class="fail">{len(items)} task(s) of the source are invalid: '
            f"not run and not scored.</p><ul>{lis}</ul></div>")


def _e(v) -> str:
    """Any value of a trace as HTML text (traces are files: a number there may be anything)."""
    return escape(str(v))


def _cost(c) -> str:
    return "-" if c is None else f"${c:.4f}"


def _img(src: str | None, alt: str) -> str:
    return f'<img src="../{href(src)}" alt="{escape(alt)}">' if src else "<div><i>no image</i></div>"


def _write_episode(out: Path, row: dict, path: Path) -> None:
    if not row.get("trace"):
        write_atomic(path, _page(row["task"], f"<h1>{escape(row['task'])}</h1><p class=fail>{escape(row.get('error') or '')}</p>"))
        return
    tp = out / row["trace"]
    try:
        tr = json.loads(tp.read_text())
    except (OSError, json.JSONDecodeError):
        write_atomic(path, _page(row["task"], f"<p>trace {escape(str(tp))} is missing</p>"))
        return
    write_atomic(path, _page(f"{tr['task']} {tr['planner']}", episode_body(tr)))


def episode_body(tr: dict) -> str:
    """One episode's page body from its trace, with links relative to a page in ``episodes/``.

    A running episode's partial trace (no ``verdict`` yet, no ``reference``) gives the steps so far.
    """
    v = tr.get("verdict")
    parts = [
        f"<p><a href=\"../report.html\">&larr; all episodes</a></p>",
        f"<h1>{escape(tr['task'])} <small>{escape(tr['category'])}</small></h1>",
        f"<p><b>Instruction:</b> {escape(tr['instruction'])}</p>",
        f"<p><b>Objects:</b> {escape(', '.join(tr['objects']))}</p>",
        f"<p><b>Planner:</b> {escape(tr['planner'])} &nbsp; <b>model:</b> {escape(str(tr.get('model')))} &nbsp; "
        f"<b>seed:</b> {_e(tr['seed'])}</p>",
    ]
    for f in tr.get("injected") or ():  # --faults: what the harness did, not the planner
        parts.append(f"<p class=\"fault\"><b>Injected fault</b> at step {_e(f['step'])} ({escape(f['fault'])}, "
                     f"{escape(f['skill'])}): {escape(f['effect'])}</p>")
    for p in tr.get("perturbed") or ():  # --perturb: what the planner's object list got wrong
        parts.append(f"<p class=\"fault\"><b>Perturbed object list</b> ({escape(p['perturbation'])}): "
                     f"{escape(p['detail'])}</p>")
    if v:
        parts += [
            f"<h2 id=\"verdict\">Verdict: {_verdict('error' if tr.get('error') else 'success' if v['success'] else 'failure')}</h2>",
            f"<p>{_e(v['steps'])} steps, reference {_e(v['reference_steps'])}</p>",
            "<ul id=\"reasons\">" + "".join(f"<li>{escape(x)}</li>" for x in v["reasons"]) + "</ul>",
        ]
    parts.append(F.unsolvable_episode_html(tr))
    if tr.get("reference") is not None:  # not while a person may be playing the task
        parts.append(f"<p><b>Reference answer:</b> {escape(' '.join(tr['reference']))}</p>")
    parts.append(f"<p><b>Executed:</b> {escape(' '.join(s['skill'] for s in tr['steps']))}</p>")
    if tr.get("system_prompt"):
        parts.append(f"<p><a href=\"../{href(tr['system_prompt'])}\">system prompt</a></p>")
    if tr.get("video"):
        parts.append(f"<video controls width=640 src=\"../{href(tr['video'])}\"></video>")
    if tr.get("error"):
        parts.append(f"<p class=fail>error: {escape(tr['error'])}</p>")
    for s in tr["steps"]:
        parts.append(_step_html(s))
    if tr.get("final_image"):
        parts.append(f"<h3>Final state</h3>{_img(tr['final_image'], 'final state')}")
    return "".join(parts)


def _step_html(s: dict) -> str:
    o = s.get("outcome") or {}
    t = s.get("trace") or {}
    infeasible = o and not o.get("feasible", True)
    lines = [f"<h3>Step {_e(s['index'])}: {escape(s['skill'])}</h3>"]
    if o:
        lines.append(f"<p><b>effect:</b> {escape(o.get('effect', ''))}"
                     + (" <span class=fail>(executed although infeasible)</span>" if infeasible else "") + "</p>")
        for f in o.get("failures", []):
            lines.append(f"<p class=fail>{escape(f['message'])}</p>")
    if t.get("description"):
        lines.append(f"<p><b>description:</b> {escape(t['description'])}</p>")
    if t.get("vote"):
        lines.append(f"<p><b>vote:</b> <code>{escape(json.dumps(t['vote']))}</code></p>")
    if t.get("discrepancy"):
        lines.append(f"<p><b>discrepancy:</b> <code>{escape(json.dumps(t['discrepancy']))}</code></p>")
    for a in t.get("affordance", []):
        status = "feasible" if a["feasible"] else "; ".join(f["message"] for f in a["failures"])
        lines.append(f"<p><span class=tag>affordance</span>{escape(a['skill'])}: {escape(status)}</p>")
    if t.get("replans"):
        lines.append(f"<p><span class=tag>replans</span>{_e(t['replans'])}</p>")
    for key, label in (("buffer_before", "buffer before"), ("buffer_after", "buffer after")):
        if t.get(key):
            lines.append(f"<p><span class=tag>{label}</span><code>{escape(json.dumps(t[key]))}</code></p>")
    if t.get("feedback"):
        lines.append("<p><span class=tag>feedback so far</span></p><ul class=feedback>"
                     + "".join(f"<li>{escape(f)}</li>" for f in t["feedback"]) + "</ul>")
    if t.get("policy"):
        lines.append(f"<p><span class=tag>policy</span>{escape(t['policy'])}</p>")
    for c in t.get("calls", []):
        lines.append(
            f"<details><summary>{escape(c['purpose'])}: {_e(c['prompt_tokens'])}+{_e(c['completion_tokens'])} tokens, "
            f"{_e(c['latency_s'])} s{' (cached)' if c.get('cached') else ''}"
            f"{', image dropped' if c.get('images_dropped') else ''}</summary>"
            f"<p>prompt</p><pre>{escape(c['user'])}</pre><p>answer</p><pre class=answer>{escape(c['raw'])}</pre></details>")
    if t.get("source") and not t.get("calls"):
        lines.append(f"<p><span class=tag>planner</span>{escape(json.dumps(t))}</p>")
    cls = "step infeasible" if infeasible else "step"
    img = _img(s.get("image"), f"the table before step {_e(s['index'])}")
    return (f"<div class=\"{cls}\"><figure style=\"margin:0\">{img}<figcaption><small>before step {_e(s['index'])}</small>"
            f"</figcaption></figure><div class=meta>{''.join(lines)}</div></div>")
