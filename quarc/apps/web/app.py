"""The web app's routes (Starlette). Build it with :func:`create_app`; serve it with :mod:`.server`.

URLs mirror the run folders, so that the report's relative links work unchanged:
``/runs/<run>/`` is a run, ``/runs/<run>/episodes/<episode>.html`` an episode, and any other
``/runs/<run>/<file>`` a file of the run (images, video, prompts; see :mod:`.guard`).
``?part=live`` gives the part of a page that changes, for the page's poller.
"""

from __future__ import annotations

import json
import secrets
from pathlib import Path
from urllib.parse import quote

from markupsafe import Markup
from starlette.applications import Starlette
from starlette.middleware import Middleware
from starlette.middleware.trustedhost import TrustedHostMiddleware
from starlette.requests import Request
from starlette.responses import FileResponse, HTMLResponse, JSONResponse, RedirectResponse, Response
from starlette.routing import Route

from quarc.apps.web import compare as cmp
from quarc.apps.web.play import play_choose, play_page, play_start, suites_offered
from quarc.apps.web.guard import inside, media_type
from quarc.apps.web.runs import Run, discover, resolve, run_url
from quarc.eval import pages
from quarc.eval.pages import views
from quarc.eval.results import EpisodeKey, invalid_tasks
from quarc.eval.table import success_table
from quarc.world.faults import FAULTS
from quarc.world.perception import PERTURBATIONS

HERE = Path(__file__).parent
#: Every page: no script, style or frame from anywhere else; no Referer leaves for another site.
SECURITY_HEADERS = {
    "Content-Security-Policy": "default-src 'self'; img-src 'self'; media-src 'self'; style-src 'self' 'unsafe-inline'; "
                               "script-src 'self'; frame-ancestors 'none'; form-action 'self'; base-uri 'none'",
    "X-Content-Type-Options": "nosniff",
    "Referrer-Policy": "same-origin",
    "X-Frame-Options": "DENY",
    "Cache-Control": "no-store",
}
LOOPBACK_HOSTS = ["127.0.0.1", "localhost", "::1", "[::1]"]
#: Pairs per page of compare's task-by-task list (each pair holds both plans, aligned step by step).
COMPARE_PAGE_SIZE = 50


class WebApp:
    """State shared by the routes: the folder served, the templates, and the play desk if any."""

    def __init__(self, root: str | Path, desk=None, play_run: str | None = None, launcher=None, remote: bool = False):
        self.root = Path(root)
        self.desk = desk
        self.play_run = play_run
        self.launcher = launcher  # quarc serve: the desk a game started from the index plays at
        self.remote = remote
        self.play_thread = None
        self.play_error: str | None = None
        self.csrf = secrets.token_urlsafe(24)
        self.env = pages.environment(HERE / "templates")  # the run's pages (quarc.eval.pages) and the app's own
        self._play_episodes: dict[int, str] = {}  # desk episode number -> episode id, seen while it ran
        self._finished_html: dict[str, tuple] = {}  # run id -> (rows version, table and episode list)
        self._compared: dict[tuple, tuple] = {}  # compare's latest two sets of episodes (see _comparison)

    def page(self, name: str, status: int = 200, **ctx) -> HTMLResponse:
        """Render template ``name``; ``live`` in ``ctx`` (the page changes still) also goes in X-Quarc-Live."""
        ctx.setdefault("play", self.desk is not None or self.launcher is not None)
        html = self.env.get_template(name).render(**ctx)
        headers = {"X-Quarc-Live": "1" if ctx["live"] else "0"} if "live" in ctx else {}
        return HTMLResponse(html, status_code=status, headers=headers)

    def runs(self) -> dict[str, Path]:
        return discover(self.root)

    def run(self, rid: str) -> Run | None:
        p = self.runs().get(rid)
        return Run(rid, p) if p is not None else None


def error_page(app: WebApp, message: str, detail: str = "", back: str | None = None, back_label: str = "",
               status: int = 404) -> Response:
    """A page that says what is not there, with the site's header and a way back."""
    return app.page("error.html", status=status, message=message, detail=detail, back=back, back_label=back_label,
                    title=message)


def _run_summary(run: Run) -> dict:
    rows = [r for r in run.rows if isinstance(r.get("planner"), str)]
    return {**views.run_info(run.id, run.config, rows, run.planners, run.status), "url": run_url(run.id),
            "progress": run.progress()}


# --- pages ----------------------------------------------------------------------------------
def runs_page(app: WebApp, request: Request) -> Response:
    runs = [_run_summary(Run(rid, p)) for rid, p in app.runs().items()]
    live = any(r["status"] == "running" for r in runs)
    name = "runs_part.html" if request.query_params.get("part") == "live" else "runs.html"
    ctx = {"live": live, "runs": runs, "root": str(app.root), "title": "runs"}
    if name == "runs.html" and app.launcher is not None:
        ctx["launch"] = {"suites": suites_offered(), "faults": sorted(FAULTS), "perturbations": sorted(PERTURBATIONS),
                         "csrf": app.csrf, "remote": app.remote, "busy": app.play_thread is not None
                         and app.play_thread.is_alive(), "error": request.query_params.get("error")}
    return app.page(name, **ctx)


def _view_args(request: Request) -> tuple[str | None, bool, int]:
    q = request.query_params
    try:
        page = int(q.get("page") or 1)
    except ValueError:
        page = 1
    return q.get("sort"), q.get("desc") == "1", page


def _finished_part(app: WebApp, run: Run, sort: str | None = None, desc: bool = False, page: int = 1) -> Markup:
    """Every table of the report, the plots and one page of the episode list: rendered again only
    when results.jsonl (or the plots) changed."""
    plots = [p for p in ("success_by_category.png", "calls_per_step.png") if (run.path / p).is_file()]
    if not any(r.get("model_calls") for r in run.rows):  # an older run's empty model-calls plot
        plots = [p for p in plots if p != "calls_per_step.png"]
    stamps = tuple((run.path / p).stat().st_mtime_ns for p in plots)
    key = (run.version, tuple(run.planners), tuple(plots), stamps, run.compared_to_paper, sort, desc, page)
    hit = app._finished_html.get(run.id)
    if hit is not None and hit[0] == key:
        return hit[1]
    rows = run.sorted_rows()
    rows_ok = [r for r in rows if isinstance(r.get("category"), str)]
    # the table beside the paper's figures: a run of --preset paper, or one quarc report --compare-paper compared
    beside = run.config.get("preset") == "paper" or run.compared_to_paper
    tables = views.tables(rows_ok, run.planners, run.config, beside_paper=beside) if rows_ok else {}
    base = run_url(run.id)
    html = Markup(app.env.get_template("run_rows.html").render(
        tables=tables, plots=[{"name": p, "href": base + p, "src": base + p} for p in plots],
        episodes=views.episode_list(rows, sort, desc, page), base=base, invalid=invalid_tasks(run.path)))
    app._finished_html[run.id] = (key, html)
    return html


def _run_context(app: WebApp, run: Run, request: Request | None = None) -> dict:
    base = run_url(run.id)
    running = []
    for lv in run.live:
        last = lv.steps[-1] if lv.steps else None
        running.append({"fid": lv.fid, "task": lv.header.get("task"), "planner": lv.header.get("planner"),
                        "seed": lv.header.get("seed"), "n": len(lv.steps), "latest": last["skill"] if last else None,
                        "effect": ((last or {}).get("outcome") or {}).get("effect", "")})
    sort, desc, page = _view_args(request) if request is not None else (None, False, 1)
    query = "".join(f"&{k}={quote(str(v))}" for k, v in (("sort", sort), ("desc", "1" if desc else None),
                                                          ("page", page if page > 1 else None)) if v)
    return {"base": base, "run_href": base, "running": running, "finished": _finished_part(app, run, sort, desc, page),
            "progress": run.progress(), "info": _run_summary(run), "live": run.status == "running" or run.outputs_pending,
            "query": query, "has_report": (run.path / "report.html").is_file()}


def run_page(app: WebApp, request: Request, run: Run) -> Response:
    ctx = _run_context(app, run, request)
    part = request.query_params.get("part")
    if part == "live":  # progress and the running episodes: changes with every step
        return app.page("run_part.html", **ctx)
    if part == "finished":  # table, plots, episode list: changes with every finished episode
        return HTMLResponse(ctx["finished"], headers={"X-Quarc-Live": "1" if ctx["live"] else "0"})
    text = json.dumps(run.public_record(), indent=1, default=str)
    return app.page("run.html", config_text=text, title=run.id, **ctx)


def _episode_view(run: Run, fid: str) -> dict | None:
    row = run.row(fid)
    if row is not None:
        tr = run.trace(row)
        if tr is None:
            return {"tr": None, "missing_task": row["task"], "live": False, "title": f"{row['task']} {row['planner']}",
                    "missing_why": row.get("error") or "the trace of this episode is missing"}
        return views.episode_view(tr, row)
    lv = run.live_episode(fid)
    if lv is not None:
        last = lv.steps[-1]["skill"] if lv.steps else None
        return {"tr": run.live_trace(lv), "live": True, "nsteps": len(lv.steps), "latest": last,
                "current_image": run.current_image(lv), "title": f"{lv.header.get('task')} (running)"}
    trace_file = inside(run.path, f"traces/{fid}.json")
    if trace_file is not None:  # written, its result row not yet appended: keep watching
        try:
            tr = json.loads(trace_file.read_text("utf-8"))
        except (OSError, json.JSONDecodeError, UnicodeDecodeError):
            return None
        if isinstance(tr, dict) and isinstance(tr.get("steps"), list) and "task" in tr:
            return {"tr": tr, "live": run.status == "running", "title": str(tr.get("task", fid))}
    return None


def episode_page(app: WebApp, request: Request, run: Run, fid: str) -> Response:
    view = _episode_view(run, fid)
    base = run_url(run.id)
    if view is None:
        return error_page(app, "No such episode", f"The run {run.id} has no episode {fid}.", base,
                          f"the episodes of {run.id}")
    url = f"{base}episodes/{quote(fid)}.html"
    ctx = {"nsteps": 0, "latest": None, "current_image": None, "unsolvable_from": None, "unsolvable_unknown": [],
           **view, "run_id": run.id, "run_href": base, "base": base, "url": url}
    if "steps" not in ctx:
        ctx["steps"] = views.steps_view(ctx["tr"]) if ctx.get("tr") else []
    if request.query_params.get("part") == "live":
        return app.page("episode_part.html", **ctx)
    return app.page("episode.html", **ctx)


def run_file(app: WebApp, run: Run, rest: str) -> Response:
    if rest == "config.json":
        return JSONResponse(run.public_record())
    p = inside(run.path, rest)
    mt = media_type(p) if p is not None else None
    if mt is None:
        return error_page(app, "No such file", f"The run {run.id} has no file {rest} that this app serves.",
                          run_url(run.id), f"the run {run.id}")
    # a run's files do not change once written (plots at most once more): the browser may keep
    # them and ask again (ETag) instead of fetching each image whenever a live part is redrawn
    return FileResponse(p, media_type=mt, headers={"Cache-Control": "no-cache"})


def runs_dispatch(app: WebApp, request: Request) -> Response:
    path = request.path_params["path"]
    runs = app.runs()
    hit = resolve(runs, path)
    if hit is None:
        return error_page(app, "No such run", f"There is no run {path.split('/')[0]} under {app.root}.")
    rid, rest = hit
    run = Run(rid, runs[rid])
    if path == rid:
        return RedirectResponse(run_url(rid), status_code=307)
    if rest == "":
        return run_page(app, request, run)
    if rest == "report.html":  # the static report quarc eval wrote, as it is on disk
        p = inside(run.path, rest)
        if p is None:
            return error_page(app, "No static report", f"The run {rid} has no report.html yet (quarc report "
                              "writes it).", run_url(rid), f"the run {rid}")
        # its own policy (that of its meta tag): its inlined script runs, nothing else does
        return FileResponse(p, media_type="text/html; charset=utf-8",
                            headers={"Cache-Control": "no-cache", "Content-Security-Policy": pages.static_csp()})
    if rest.startswith("episodes/") and rest.endswith(".html"):
        return episode_page(app, request, run, rest[len("episodes/"):-len(".html")])
    return run_file(app, run, rest)


def compare_page(app: WebApp, request: Request) -> Response:
    runs = {rid: Run(rid, p) for rid, p in app.runs().items()}
    q = request.query_params
    ids = list(runs)
    sel = {"a": q.get("a"), "pa": q.get("pa"), "b": q.get("b"), "pb": q.get("pb")}
    if not sel["a"] and ids:  # default: the first run with two planners, else the first two runs
        two = next((r for r in runs.values() if len(r.planners) > 1), None)
        if two is not None:
            sel = {"a": two.id, "pa": two.planners[0], "b": two.id, "pb": two.planners[1]}
        else:
            sel = {"a": ids[0], "pa": None, "b": ids[min(1, len(ids) - 1)], "pb": None}
    missing = []
    for side in ("a", "b"):
        r = runs.get(sel[side] or "")
        if r is None:
            continue
        if not sel["p" + side]:  # nothing asked: the run's first planner
            sel["p" + side] = r.planners[0] if r.planners else None
        elif sel["p" + side] not in r.planners:  # asked for one the run lacks: said, never swapped
            missing.append(f"{side.upper()}: the run {r.id} has no planner {sel['p' + side]} "
                           f"(its planners: {', '.join(r.planners) or 'none yet'})")
    offered = {rid: r.planners for rid, r in runs.items()}
    ctx = {"run_ids": ids, "offered": offered, "offered_json": json.dumps(offered), "sel": sel, "result": None,
           "error": None, "missing": missing, "title": "compare"}
    ra, rb = runs.get(sel["a"] or ""), runs.get(sel["b"] or "")
    if q.get("a") and (ra is None or rb is None):
        ctx["error"] = "no such run: " + ", ".join(x for x in (sel["a"], sel["b"]) if x not in runs)
        return app.page("compare.html", status=404, **ctx)
    if missing:
        return app.page("compare.html", status=404, **ctx)
    if ra is not None and rb is not None and sel["pa"] and sel["pb"]:
        pairs, only_a, only_b, tables, label_a, label_b = _comparison(app, ra, sel["pa"], rb, sel["pb"])
        _, _, page = _view_args(request)
        size = COMPARE_PAGE_SIZE
        pages_n = max(1, -(-len(pairs) // size))
        page = min(max(1, page), pages_n)
        shown = pairs[(page - 1) * size:page * size]  # a page of pairs: the tally counts all
        for c in shown:
            c.fid_a = EpisodeKey.of(c.a).fid
            c.fid_b = EpisodeKey.of(c.b).fid
        pick = "&".join(f"{k}={quote(str(v))}" for k, v in sel.items() if v)
        ctx["pager"] = {"page": page, "pages": pages_n, "total": len(pairs), "first": (page - 1) * size + 1,
                        "last": (page - 1) * size + len(shown), "query": pick}
        ctx["result"] = {"pairs": shown, "n_pairs": len(pairs), "only_a": only_a, "only_b": only_b, "tally": tables[2],
                         "label_a": label_a, "label_b": label_b, "table_a": tables[0], "table_b": tables[1],
                         "marks_a": views.marks(ra.config), "marks_b": views.marks(rb.config),
                         "base_a": run_url(ra.id), "base_b": run_url(rb.id)}
    return app.page("compare.html", **ctx)


def _comparison(app: WebApp, ra: Run, pa: str, rb: Run, pb: str) -> tuple:
    """The pairs of two sets of episodes, those on one side only, both success tables and the
    tally: made again only when either results.jsonl changed (a page of compare shows a few)."""
    key = (ra.id, ra.version, pa, rb.id, rb.version, pb)
    hit = app._compared.get(key)
    if hit is not None:
        return hit
    rows_a = [r for r in ra.sorted_rows() if r["planner"] == pa]
    rows_b = [r for r in rb.sorted_rows() if r["planner"] == pb]
    pairs, only_a, only_b = cmp.compare_rows(rows_a, rows_b)
    label_a, label_b = f"{ra.id} · {pa}", f"{rb.id} · {pb}"
    ok_a = [dict(r, planner=label_a) for r in rows_a if isinstance(r.get("category"), str)]
    ok_b = [dict(r, planner=label_b) for r in rows_b if isinstance(r.get("category"), str)]
    tables = (success_table(ok_a, [label_a]), success_table(ok_b, [label_b]), cmp.tally(pairs))
    app._compared.clear()  # the latest comparison only: a reader pages through one at a time
    app._compared[key] = (pairs, only_a, only_b, tables, label_a, label_b)
    return app._compared[key]


def static(app: WebApp, request: Request) -> Response:
    name = request.path_params["name"]
    if name not in pages.ASSETS:
        return Response("not found\n", status_code=404, media_type="text/plain")
    return FileResponse(pages.STATIC / name, media_type=pages.ASSETS[name])


# --- the app --------------------------------------------------------------------------------
class _SecurityHeaders:
    """Adds :data:`SECURITY_HEADERS` to every response (pure ASGI, so streaming files stay streamed)."""

    def __init__(self, app):
        self.app = app

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            return await self.app(scope, receive, send)

        async def send_with_headers(message):
            if message["type"] == "http.response.start":
                headers = list(message.get("headers", []))
                present = {k.lower() for k, _ in headers}
                for k, v in SECURITY_HEADERS.items():
                    if k.lower().encode() not in present:
                        headers.append((k.lower().encode(), v.encode()))
                message = {**message, "headers": headers}
            await send(message)

        await self.app(scope, receive, send_with_headers)


def create_app(root: str | Path, desk=None, play_run: str | None = None, remote: bool = False,
               host: str | None = None, launcher=None) -> Starlette:
    """The app serving the runs under ``root``; with ``desk``, also the play page for ``play_run``;
    with ``launcher`` (a desk, ``quarc serve``), a form on the index that starts playing a task.

    Unless ``remote``, requests must name a loopback host (a page of another site that resolves
    its name to 127.0.0.1 cannot read the runs): the usual names and ``host``, the address it
    serves on (``--host 127.0.0.2`` is loopback too, and its URL is the one printed).
    """
    state = WebApp(root, desk, play_run, launcher=launcher, remote=remote)

    def sync(fn):
        def endpoint(request):
            return fn(state, request)
        return endpoint

    async def choose(request):
        return await play_choose(state, request)

    async def start(request):
        return await play_start(state, request)

    routes = [
        Route("/", sync(runs_page)),
        Route("/runs/{path:path}", sync(runs_dispatch)),
        Route("/compare", sync(compare_page)),
        Route("/play", sync(play_page)),
        Route("/play/choose", choose, methods=["POST"]),
        Route("/play/start", start, methods=["POST"]),
        Route("/static/{name}", sync(static)),
        Route("/favicon.ico", lambda request: Response(status_code=204)),
    ]
    middleware = [Middleware(_SecurityHeaders)]
    if not remote:
        own = [host.strip("[]"), f"[{host.strip('[]')}]"] if host else []
        allowed = LOOPBACK_HOSTS + [h for h in own if h not in LOOPBACK_HOSTS]
        middleware.append(Middleware(TrustedHostMiddleware, allowed_hosts=allowed))
    app = Starlette(routes=routes, middleware=middleware)
    app.state.web = state
    return app
