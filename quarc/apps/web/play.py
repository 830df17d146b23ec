"""The play page: a person as the planner, through the desk of :mod:`quarc.planners.human`.

The page shows the desk's turn (camera image, instruction, object list, lettered skills, the
feedback of refused choices) and posts the choice; while the episode executes or ends it polls,
and once the episode's result row is written it shows the verdict. A choice is taken only from
this app's own page: same origin, and the form's token.
"""

from __future__ import annotations

import asyncio
import hmac
from pathlib import Path
from urllib.parse import parse_qs, quote, urlsplit

from starlette.requests import Request
from starlette.responses import RedirectResponse, Response

from quarc.apps.web.runs import run_url
from quarc.eval.results import EpisodeKey, file_id
from quarc.tasks import fetched
from quarc.tasks.skills import DONE
from quarc.tasks.sources import SUITES


def _play_context(app) -> dict:
    desk = app.desk
    snap = desk.snapshot() if desk is not None else {"phase": "idle", "turn": None, "episode": 0, "task_id": None,
                                                     "planner": None, "last": None, "attached": False}
    run = app.run(app.play_run) if app.play_run else None
    ctx = {**snap, "csrf": app.csrf, "base": run_url(run.id) if run else "/", "row": None, "finished": False,
           "yours_done": False,
           "episode_url": None, "title": "play", "play_error": getattr(app, "play_error", None)}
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
            fid = EpisodeKey.of(row).fid
            left = run.progress()["left"]
            ctx.update(phase="over", row=row, finished=snap["phase"] == "closed" or run.status != "running" or left == 0,
                       yours_done=_person_left(run, snap["planner"]) == 0,
                       episode_url=f"{run_url(run.id)}episodes/{quote(fid)}.html")
    return ctx


def _person_left(run, planner: str | None) -> int | None:
    """The episodes of ``planner`` (the one the person plays as) not yet played: the run is every
    planner times the same episodes, so each has ``total / planners`` (None when unknown)."""
    named = run.config.get("planners") or []
    if run.total is None or planner not in named:
        return None
    return max(0, run.total // len(named) - sum(1 for r in run.rows if r.get("planner") == planner))


def play_page(app, request: Request) -> Response:
    ctx = _play_context(app)
    settled = ((ctx["phase"] == "over" and ctx["finished"]) or (ctx["phase"] in ("idle", "closed") and not ctx["attached"])
               or bool(ctx["play_error"]))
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


def suites_offered() -> list[str]:
    """The suites the index offers to play: the registered ones whose tasks are here."""
    out = []
    for name in SUITES.names():
        if name in fetched.RELEASES and not fetched.folder(fetched.RELEASES[name]).is_dir():
            continue  # not fetched here (quarc tasks fetch)
        out.append(name)
    return out


def _free_folder(root, name: str) -> Path:
    base = Path(root) / "play"
    out, n = base / name, 1
    while out.exists():
        n += 1
        out = base / f"{name}-{n}"
    return out


def _launch_config(root, form: dict):
    """The :class:`EvalConfig` of a game started from the index, checked as ``quarc play`` checks
    its options; raises :class:`QuarcError` with the one line to show."""
    from quarc.errors import QuarcError  # the runner and its checks load only when a game is started from the index
    from quarc.eval.runconfig import PAPER_IMAGE_SIZE  # the runner and its checks load only when a game is started from the index
    from quarc.eval.runner import EvalConfig  # the runner and its checks load only when a game is started from the index
    from quarc.suites import load_tasks  # the runner and its checks load only when a game is started from the index
    from quarc.world.faults import parse_faults  # the runner and its checks load only when a game is started from the index
    from quarc.world.perception import parse_perturbations  # the runner and its checks load only when a game is started from the index

    def one(key, default=""):
        return form.get(key, [default])[0].strip()

    suite, task, sim = one("tasks", "quarc"), one("task"), one("sim", "symbolic")
    from quarc.world.worlds import WORLDS  # the runner and its checks load only when a game is started from the index

    renders = WORLDS.load(sim).renders  # any registered world; an unknown name: "did you mean"
    try:
        seed = int(one("seed", "0") or 0)
    except ValueError:
        raise QuarcError(f"the seed must be a whole number, not {one('seed')!r}") from None
    if not task:
        raise QuarcError("name the task to play (e.g. obstacles/1)")
    load_tasks(suite).get(task)  # an unknown suite or task id: an error with "did you mean"
    faults = parse_faults(one("faults").split())
    perturb = parse_perturbations(one("perturb").split())
    out = _free_folder(root, f"{file_id(task)}-{sim}")
    return EvalConfig(tasks=suite, planners=["human"], task_ids=[task], seeds=[seed], sim=sim, physics="fast",
                      image_size=PAPER_IMAGE_SIZE if renders else None, out=str(out), cache="off",
                      progress=False, faults=faults, perturb=perturb)


async def play_start(app, request: Request) -> Response:
    """Start playing a task chosen on the index (``quarc serve`` on loopback): the same origin and
    form token rules as a choice; the run is written under the served folder's ``play/``."""
    import threading  # the runner and its checks load only when a game is started from the index

    from quarc.errors import QuarcError  # the runner and its checks load only when a game is started from the index
    from quarc.eval.runner import run_eval  # the runner and its checks load only when a game is started from the index

    if app.launcher is None:
        return Response("playing is not offered here\n", status_code=404, media_type="text/plain")
    if app.remote:
        return Response("refused: playing is offered only on a loopback address\n", status_code=403,
                        media_type="text/plain")
    if not _same_origin(request):
        return Response("refused: a game must be started from this app's own page\n", status_code=403,
                        media_type="text/plain")
    form = parse_qs((await request.body()).decode("utf-8", "replace"))
    if not hmac.compare_digest(form.get("csrf", [""])[0].encode(), app.csrf.encode()):
        return Response("refused: stale or foreign form; reload the page\n", status_code=403, media_type="text/plain")
    if app.play_thread is not None and app.play_thread.is_alive():
        return RedirectResponse("/play", status_code=303)
    try:
        cfg = await asyncio.to_thread(_launch_config, app.root, form)
    except QuarcError as e:
        return RedirectResponse("/?error=" + quote(str(e)), status_code=303)
    desk = app.launcher
    rid = Path(cfg.out).relative_to(app.root).as_posix()
    app.desk, app.play_run, app.play_error = desk, rid, None
    app._play_episodes.clear()
    desk.attach()

    def play():
        try:
            run_eval(cfg, log=lambda m: None, desk=desk)
        except Exception as e:  # shown on /play: the game could not go on
            app.play_error = str(e) or type(e).__name__
        finally:
            desk.close()

    app.play_thread = threading.Thread(target=play, name="quarc-play", daemon=True)
    app.play_thread.start()
    return RedirectResponse("/play", status_code=303)

