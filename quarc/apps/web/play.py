"""The play page: a person as the planner, through the desk of :mod:`quarc.planners.human`.

The page shows the desk's turn (camera image, instruction, object list, lettered skills, the
feedback of refused choices) and posts the choice; while the episode executes or ends it polls,
and once the episode's result row is written it shows the verdict. A choice is taken only from
this app's own page: same origin, and the form's token.
"""

from __future__ import annotations

import asyncio
import hmac
from urllib.parse import parse_qs, quote, urlsplit

from starlette.requests import Request
from starlette.responses import RedirectResponse, Response

from quarc.apps.web.runs import run_url
from quarc.eval.results import episode_id, file_id
from quarc.tasks.skills import DONE


def _play_context(app) -> dict:
    desk = app.desk
    snap = desk.snapshot() if desk is not None else {"phase": "idle", "turn": None, "episode": 0, "task_id": None,
                                                     "planner": None, "last": None, "attached": False}
    run = app.run(app.play_run) if app.play_run else None
    ctx = {**snap, "csrf": app.csrf, "base": run_url(run.id) if run else "/", "row": None, "finished": False,
           "episode_url": None, "title": "play"}
    if run is None or snap["episode"] == 0:
        return ctx
    mine = [lv for lv in run.live if lv.header.get("planner") == snap["planner"] and lv.header.get("task") == snap["task_id"]]
    if mine:
        app._play_episodes[snap["episode"]] = mine[-1].episode
    if snap["phase"] in ("checking", "executing", "closed", "idle") and not mine:
        eid = app._play_episodes.get(snap["episode"])
        row = run.row(file_id(eid)) if eid else next(
            (r for r in reversed(run.rows) if r.get("planner") == snap["planner"] and r.get("task") == snap["task_id"]), None)
        if row is not None:
            fid = file_id(episode_id(row["planner"], row["task"], row["seed"]))
            ctx.update(phase="over", row=row, finished=snap["phase"] == "closed" or run.status != "running",
                       episode_url=f"{run_url(run.id)}episodes/{quote(fid)}.html")
    return ctx


def play_page(app, request: Request) -> Response:
    ctx = _play_context(app)
    settled = (ctx["phase"] == "over" and ctx["finished"]) or (ctx["phase"] == "idle" and not ctx["attached"])
    live = not settled
    name = "play_part.html" if request.query_params.get("part") == "live" else "play.html"
    return app.page(name, live=live, **ctx)


def _same_origin(request: Request) -> bool:
    origin = request.headers.get("origin")
    if origin is None or origin == "null":
        return origin is None
    host = request.headers.get("host", "")
    return urlsplit(origin).netloc == host


async def play_choose(app, request: Request) -> Response:
    if app.desk is None:
        return Response("nobody is playing here\n", status_code=404, media_type="text/plain")
    if not _same_origin(request):
        return Response("refused: a choice must come from this app's own page\n", status_code=403, media_type="text/plain")
    form = parse_qs((await request.body()).decode("utf-8", "replace"))
    if not hmac.compare_digest(form.get("csrf", [""])[0].encode(), app.csrf.encode()):
        return Response("refused: stale or foreign form; reload /play\n", status_code=403, media_type="text/plain")
    try:
        number = int(form.get("turn", [""])[0])
    except ValueError:
        return Response("refused: no turn number\n", status_code=400, media_type="text/plain")
    skill = form.get("skill", [""])[0]
    refused = app.desk.choose(number, skill)
    if refused and "skill set" in refused:
        return Response(f"refused: {refused}\n", status_code=400, media_type="text/plain")
    if refused is None:
        # the next page shows the next turn (or the verdict) rather than a transient "executing"
        await asyncio.to_thread(app.desk.wait_change, number, 30.0, skill != DONE)
    return RedirectResponse("/play", status_code=303)
