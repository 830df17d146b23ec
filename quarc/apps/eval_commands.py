"""``quarc eval``, ``quarc report``, ``quarc demo`` and ``quarc bench loop``."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from quarc.apps.bench_loop import bench_loop
from quarc.apps.demo import run_demo
from quarc.apps.models_commands import add_model_arguments, model_options
from quarc.apps.output import open_output
from quarc.apps.web.commands import add_serve_arguments, serve_eval
from quarc.errors import QuarcError, UnknownNameError
from quarc.eval.results import read_results
from quarc.eval.runner import EvalConfig, run_eval
from quarc.eval.summary import write_outputs
from quarc.eval.table import markdown
from quarc.models.cache import default_cache_path
from quarc.planners import names
from quarc.world.worlds import WORLDS


def _size(text: str) -> tuple[int, int] | None:
    if text in ("none", "off", "0"):
        return None
    w, _, h = text.lower().partition("x")
    return int(w), int(h)


def add_parsers(sub, bench_sub) -> None:
    e = sub.add_parser("eval", help="evaluate planners and models on a suite (results, table, report)")
    e.add_argument("--tasks", default="quarc", help="suite name (quarc), task file or folder")
    e.add_argument("--planner", action="append", dest="planners", help="planner name (repeatable; default cot-sc-sa)")
    add_model_arguments(e, default="local", cache_default="readwrite")
    e.add_argument("--categories", nargs="+", default=[], help="category keys or names (default: all)")
    e.add_argument("--task", action="append", dest="task_ids", default=[], help="only this task id (repeatable)")
    e.add_argument("--limit", type=int, help="at most N tasks per category")
    e.add_argument("--seeds", nargs="+", type=int, default=[0])
    e.add_argument("--workers", type=int, default=1, help="episodes run at once")
    e.add_argument("--backend", default="local", choices=["local", "ray"], help="local processes or a Ray cluster")
    e.add_argument("--ray-address", help="address of an existing Ray cluster (default: start a local one)")
    e.add_argument("--out", default="runs/eval", help="output folder")
    e.add_argument("--resume", action="store_true", help="continue an interrupted run in --out")
    e.add_argument("--retry-errors", action="store_true", help="with --resume: rerun episodes that ended in an error")
    e.add_argument("--sim", default="mujoco", choices=WORLDS.names())
    e.add_argument("--physics", default="fast", choices=["fast", "full"])
    e.add_argument("--image-size", default="960x540", help="observation image WxH, or none")
    e.add_argument("--video", action="store_true", help="record an mp4 of every episode (MuJoCo)")
    e.add_argument("--temperature", type=float, default=0.0)
    e.add_argument("--max-tokens", type=int)
    e.add_argument("--constrain", choices=["auto", "on", "off"], default="auto",
                   help="grammar-constrained answers (auto: on for the embedded model)")
    e.add_argument("--max-replans", type=int, default=5)
    e.add_argument("--samples", type=int, default=5, help="samples per step of sc-sample")
    e.add_argument("--quiet", action="store_true", help="no progress lines")
    add_serve_arguments(e, flag=True)
    e.set_defaults(func=cmd_eval)

    r = sub.add_parser("report", help="rebuild summary, table, plots and report.html of a run folder")
    r.add_argument("out")
    r.set_defaults(func=cmd_report)

    b = bench_sub.add_parser("loop", help="the harness's own cost per planning step, with a zero-latency replayed model")
    b.add_argument("--json", default="-", help="output path or - (default)")
    b.add_argument("--sim", default="mujoco", choices=WORLDS.names())
    b.add_argument("--physics", default="fast", choices=["fast", "full"])
    b.add_argument("--image-size", default="960x540")
    b.add_argument("--planner", default="cot-sc-sa")
    b.add_argument("--tasks", default="quarc")
    b.add_argument("--episodes", type=int, default=5, help="one task of each category, this many in all")
    b.set_defaults(func=cmd_bench_loop)

    q = sub.add_parser("demo", help="run the offline demo")
    q.add_argument("--out", default="runs/demo", help="folder for the demo's results")
    q.add_argument("--model", default="local", help="model for the closed-loop part (default: the embedded one)")
    q.add_argument("--sim", choices=WORLDS.names(), help="world (default: mujoco when installed)")
    q.add_argument("--fresh", action="store_true", help="start over instead of reusing runs/demo")
    q.set_defaults(func=cmd_demo)


def config_from_args(args) -> EvalConfig:
    return EvalConfig(
        tasks=args.tasks, planners=args.planners or ["cot-sc-sa"], model=args.model, base_url=args.base_url,
        model_options=model_options(args),
        categories=args.categories, task_ids=args.task_ids, limit=args.limit, seeds=args.seeds, workers=args.workers,
        backend=args.backend, ray_address=args.ray_address, out=args.out, resume=args.resume, retry_errors=args.retry_errors, sim=args.sim,
        physics=args.physics, image_size=_size(args.image_size), video=args.video, temperature=args.temperature,
        max_tokens=args.max_tokens, constrain={"auto": None, "on": True, "off": False}[args.constrain],
        cache=args.cache, cache_path=args.cache_path or str(default_cache_path()), max_replans=args.max_replans, samples=args.samples,
        progress=not args.quiet,
    )


def cmd_eval(args) -> int:
    cfg = config_from_args(args)
    for p in cfg.planners:
        if p not in names():
            raise UnknownNameError("planner", p, names())
    if args.serve:
        return serve_eval(cfg, args.host, args.port, args.allow_remote)
    if "human" in cfg.planners:
        raise QuarcError("the planner 'human' needs a person at the web app: add --serve (or use quarc play)")
    summary = run_eval(cfg, log=lambda m: print(m, file=sys.stderr))
    print(markdown(summary["table"]))
    print(f"\nresults: {cfg.out}/results.jsonl\nreport:  {summary['report']}")
    return 0


def cmd_report(args) -> int:
    out = Path(args.out)
    if not (out / "config.json").exists():
        raise QuarcError(f"{out} holds no run (no config.json)")
    cfg = EvalConfig(**json.loads((out / "config.json").read_text())["config"])
    rows = read_results(out / "results.jsonl")
    summary = write_outputs(cfg, rows, out)
    print(summary["report"])
    return 0


def cmd_bench_loop(args) -> int:
    res = bench_loop(sim=args.sim, physics=args.physics, image_size=_size(args.image_size), planner=args.planner,
                     tasks=args.tasks, episodes=args.episodes)
    text = json.dumps(res, indent=1)
    if args.json != "-":
        with open_output(args.json) as f:
            f.write(text + "\n")
    print(text)
    return 0


def cmd_demo(args) -> int:
    return run_demo(out=args.out, model=args.model, sim=args.sim, resume=not args.fresh)
