"""``quarc serve``, ``quarc play`` and the ``--serve`` of ``quarc eval``.

Imports nothing heavy at module level: the web stack is imported when a command serves.
"""

from __future__ import annotations

import contextlib
import json
import signal
import sys
import time
import webbrowser
from importlib.util import find_spec
from pathlib import Path

from quarc.apps.argtypes import add_robustness_arguments, image_size
from quarc.apps.output import print_tables
from quarc.errors import QuarcError
from quarc.files import write_atomic
from quarc.eval.results import file_id
from quarc.eval.runconfig import PAPER_IMAGE_SIZE
from quarc.eval.runner import EvalConfig, folder_lock, run_eval
from quarc.planners.human import Desk
from quarc.planners.registry import needs_person
from quarc.suites import load_tasks
from quarc.world.faults import parse_faults
from quarc.world.perception import parse_perturbations

DEFAULT_PORT = 8765


def add_serve_arguments(p, flag: bool = False) -> None:
    """``--host --port --allow-remote`` (and ``--serve`` itself when ``flag``)."""
    g = p.add_argument_group("web app")
    if flag:
        g.add_argument("--serve", action="store_true",
                       help="serve the run in the web app while it is written (and after, until Ctrl-C)")
    g.add_argument("--host", default="127.0.0.1", help="address to listen on (default 127.0.0.1, this machine only)")
    g.add_argument("--port", type=int, default=DEFAULT_PORT, help=f"port (default {DEFAULT_PORT}; 0 takes a free one)")
    g.add_argument("--allow-remote", action="store_true",
                   help="allow a --host that is not loopback: anyone who reaches it can read the runs")


def add_parsers(sub, bench_sub) -> None:
    s = sub.add_parser("serve", help="the web app: runs (live while written), episodes, compare, play")
    s.add_argument("folder", nargs="?", default="runs", help="folder of runs, or one run folder (default: runs)")
    add_serve_arguments(s)
    s.set_defaults(func=cmd_serve)

    p = sub.add_parser("play", help="be the planner: play tasks in the web app (a human baseline run)")
    p.add_argument("--tasks", default="quarc",
                   help="suite name (quarc, quarc-plus, quarc-v1 once fetched), task file or folder")
    p.add_argument("--task", action="append", dest="task_ids", required=True, help="task id to play (repeatable)")
    p.add_argument("--seeds", nargs="+", type=int, default=[0])
    p.add_argument("--sim", default="mujoco", choices=["mujoco", "symbolic"])
    p.add_argument("--physics", default="fast", choices=["fast", "full"])
    p.add_argument("--image-size", default=PAPER_IMAGE_SIZE, type=image_size,
                   help="camera image WxH (MuJoCo), or none (default 1920x1080)")
    p.add_argument("--out", help="run folder (default runs/play/<task>-<sim>)")
    p.add_argument("--resume", action="store_true", help="continue the run in --out")
    p.add_argument("--open", action="store_true", help="open the page in this machine's web browser")
    add_robustness_arguments(p)
    add_serve_arguments(p)
    p.set_defaults(func=cmd_play)

    b = bench_sub.add_parser("web", help="what watching a run costs: the live file per step, page and poll times")
    b.add_argument("--json", default="-", help="output path or - (default)")
    b.add_argument("--repeats", type=int, default=7)
    b.set_defaults(func=cmd_bench_web)


def _web_stack() -> None:
    """A clear line, not a traceback, when the web extra is not installed."""
    missing = [m for m in ("starlette", "uvicorn", "jinja2") if find_spec(m) is None]
    if missing:
        raise QuarcError(f"the web app needs {', '.join(missing)}: pip install 'quarc[web]'")


def cmd_serve(args) -> int:
    _web_stack()
    from quarc.apps.web.app import create_app  # the web extra (starlette, jinja2), only when serving
    from quarc.apps.web.server import Server, bind, check_bind, is_loopback, url_of  # uvicorn, likewise

    check_bind(args.host, args.allow_remote)
    folder = Path(args.folder)
    if not folder.is_dir():
        raise QuarcError(f"{folder} is not a folder (pass a folder of runs, or one run folder)")
    sock = bind(args.host, args.port)
    from quarc.apps.web.runs import discover  # the run index is read only when serving (not for quarc --help)

    one_run = list(discover(folder).values()) == [folder]  # a run folder itself: no play/ inside it
    app = create_app(folder, remote=not is_loopback(args.host), host=args.host,
                     launcher=None if one_run else Desk())  # the desk a game started from the index plays at
    print(f"quarc: serving {folder} at {url_of(sock)} (Ctrl-C to stop)", flush=True)
    Server(app, sock).run()
    return 0


def cmd_play(args) -> int:
    ts = load_tasks(args.tasks)
    for tid in args.task_ids:
        ts.get(tid)  # an unknown id is an error with "did you mean"
    out = args.out or str(Path("runs") / "play" / f"{file_id(args.task_ids[0])}{'+' if len(args.task_ids) > 1 else ''}-{args.sim}")
    cfg = EvalConfig(tasks=args.tasks, planners=["human"], task_ids=list(args.task_ids), seeds=args.seeds, sim=args.sim,
                     physics=args.physics, image_size=args.image_size, out=out, resume=args.resume, cache="off",
                     faults=parse_faults(args.faults), perturb=parse_perturbations(args.perturb))
    return serve_eval(cfg, args.host, args.port, args.allow_remote, open_browser=args.open)


def cmd_bench_web(args) -> int:
    from quarc.apps.web.bench import bench_web  # the web extra, only when the bench runs

    text = json.dumps(bench_web(repeats=args.repeats), indent=1)
    print(text)
    if args.json != "-":
        write_atomic(args.json, text + "\n")
    return 0


def check_human(cfg) -> None:
    """A planner that needs a person (``human``) plays in the serving process: one worker, local
    backend, --serve."""
    people = [p for p in cfg.planners if needs_person(p)]
    if people and (cfg.workers != 1 or cfg.backend != "local"):
        raise QuarcError(f"the planner {people[0]!r} plays in the serving process: use --workers 1 and --backend local")


def serve_eval(cfg, host: str, port: int, allow_remote: bool, open_browser: bool = False, log=None) -> int:
    """Run (or resume) the evaluation ``cfg`` with the web app serving its run folder.

    With the planner ``human`` the app's play page is where the person chooses. Once the run is
    finished the app goes on serving until Ctrl-C (or SIGTERM).
    """
    _web_stack()
    from quarc.apps.web.app import create_app, run_url  # the web extra (starlette, jinja2), only when serving
    from quarc.apps.web.server import Server, bind, check_bind, is_loopback, url_of  # uvicorn, likewise

    log = log or (lambda m: print(m, file=sys.stderr))
    check_bind(host, allow_remote)
    check_human(cfg)
    human = any(needs_person(p) for p in cfg.planners)
    out = Path(cfg.out)
    rid = out.resolve().name
    desk = Desk() if human else None  # where the person plays: this app's play page, this run's planner
    writing = contextlib.ExitStack()  # the folder's one writer: refused before a port is taken
    writing.enter_context(folder_lock(cfg, "play" if human else "eval --serve"))
    try:
        sock = bind(host, port)
    except BaseException:
        writing.close()
        raise
    server = Server(create_app(out, desk=desk, play_run=rid if human else None, remote=not is_loopback(host),
                               host=host), sock)
    server.start()
    url = url_of(sock, "/play" if human else run_url(rid))
    print(f"quarc: {'play at' if human else 'serving the run at'} {url}", flush=True)
    if open_browser:
        webbrowser.open(url)
    previous = signal.signal(signal.SIGTERM, _interrupt)
    finished = False
    try:
        if desk is not None:
            desk.attach()
        try:
            summary = run_eval(cfg, log=log, desk=desk)
        finally:
            if desk is not None:
                desk.close()
            writing.close()  # served, no longer written
        finished = True
        print_tables(summary, cfg)
        print(f"\nresults: {cfg.out}/results.jsonl\nreport:  {summary['report']}")
        print(f"quarc: the run is finished; still serving {url_of(sock, run_url(rid))} (Ctrl-C to stop)", flush=True)
        while True:
            time.sleep(3600)
    except KeyboardInterrupt:
        if not finished:
            print(f"\nquarc: interrupted; continue with --resume --out {cfg.out}", file=sys.stderr)
            return 130
        return 0
    finally:
        writing.close()
        signal.signal(signal.SIGTERM, previous)
        server.stop()
    return 0


def _interrupt(signum, frame):
    raise KeyboardInterrupt
