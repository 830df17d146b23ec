"""``quarc eval``, ``quarc report``, ``quarc demo`` and ``quarc bench loop``."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from quarc.apps.argtypes import (add_robustness_arguments, image_size, non_negative_int, output_dir, output_file,
                                 positive_float, positive_int, positive_int_list, temperature, variant_count)
from quarc.apps.bench_files import bench_files
from quarc.apps.bench_loop import bench_loop
from quarc.apps.demo import run_demo
from quarc.apps.models_commands import add_model_arguments, model_options
from quarc.apps.output import open_output, print_tables
from quarc.apps.web.commands import add_serve_arguments, serve_eval
from quarc.errors import QuarcError
from quarc.eval.paper import PRESETS, is_v1_source
from quarc.eval.lock import run_lock
from quarc.eval.results import read_results
from quarc.eval.runconfig import PAPER_IMAGE_SIZE, check_config, read_run_record
from quarc.eval.runner import EvalConfig, run_episodes, run_eval
from quarc.eval.summary import write_outputs
from quarc.models.cache import default_cache_path
from quarc.planners.registry import needs_person
from quarc.world.faults import parse_faults
from quarc.world.perception import parse_perturbations
from quarc.world.worlds import WORLDS, takes_setting


def add_parsers(sub, bench_sub) -> None:
    e = sub.add_parser("eval", help="evaluate planners and models on a suite (results, table, report)")
    e.add_argument("--tasks", default=None, help="suite name (quarc, quarc-plus, quarc-v1 once fetched), task file or "
                                                  "folder (default: quarc; with --preset paper: quarc-v1)")
    e.add_argument("--planner", action="append", dest="planners", help="planner name (repeatable; default cot-sc-sa)")
    e.add_argument("--preset", choices=sorted(PRESETS), default=None,
                   help="paper: the paper's five planners on quarc-v1 with its settings (gpt-4o unless --model, "
                        "temperature 0, 5 replans, 1920x1080), and the table beside the paper's figures")
    add_model_arguments(e, default=None, cache_default="readwrite")
    e.add_argument("--categories", nargs="+", default=[], help="category keys or names (default: all)")
    e.add_argument("--task", action="append", dest="task_ids", default=[], help="only this task id (repeatable)")
    e.add_argument("--limit", type=positive_int, help="at most N tasks per category")
    e.add_argument("--seeds", nargs="+", type=non_negative_int, default=[0], help="seeds (each once)")
    e.add_argument("--workers", type=positive_int, default=1, help="episodes run at once")
    e.add_argument("--concurrency", type=positive_int, default=None, metavar="K",
                   help="episodes in flight per worker while others wait on a model server (default 8 for a "
                        "model behind a server, 1 otherwise; e.g. 16-32 for an API model)")
    e.add_argument("--rpm", type=positive_int, default=None, help="at most N requests per minute to the model server, "
                   "shared by every episode of the run (a 429's Retry-After pauses them all)")
    e.add_argument("--tpm", type=positive_int, default=None, help="at most N tokens per minute, likewise")
    e.add_argument("--backend", default="local", choices=["local", "ray"], help="local processes or a Ray cluster")
    e.add_argument("--ray-address", help="address of an existing Ray cluster (default: start a local one)")
    e.add_argument("--out", default="runs/eval", type=output_dir, help="output folder (new or empty; --resume: a run's)")
    e.add_argument("--resume", action="store_true", help="continue an interrupted run in --out")
    e.add_argument("--retry-errors", action="store_true", help="with --resume: rerun episodes that ended in an error")
    e.add_argument("--sim", default="mujoco", choices=WORLDS.names())
    e.add_argument("--physics", default="fast", choices=["fast", "full"])
    e.add_argument("--image-size", default=PAPER_IMAGE_SIZE, type=image_size,
                   help="observation image WxH, or none (default 1920x1080, the paper's camera)")
    e.add_argument("--video", action="store_true", help="record an mp4 of every episode (MuJoCo)")
    e.add_argument("--temperature", type=temperature, default=0.0)
    e.add_argument("--max-tokens", type=positive_int)
    e.add_argument("--constrain", choices=["auto", "on", "off"], default="auto",
                   help="grammar-constrained answers (auto: on for the embedded model)")
    e.add_argument("--knowledge", choices=["auto", "on", "off"], default="auto",
                   help="tell model planners the scene facts the task's suite states (staging spot, door, camera; "
                        "auto: only cot-sc-sav, the paper's planners keep the paper's prompt)")
    e.add_argument("--max-replans", type=non_negative_int, default=5)
    e.add_argument("--samples", type=positive_int, default=5, help="samples per step of sc-sample")
    e.add_argument("--stop-after-unreachable", type=non_negative_int, default=3, metavar="N",
                   help="stop scheduling episodes after N in a row could not reach the model (0: never; default 3)")
    e.add_argument("--paraphrases", type=variant_count, default=0, metavar="K",
                   help="K phrasings per task from the generator's templates (the task's own first; built-in suites)")
    e.add_argument("--jitter", type=variant_count, default=0, metavar="N",
                   help="N layouts per task, bowls moved within their constraint's region (the task's own first)")
    e.add_argument("--variant-seed", type=non_negative_int, default=0, help="seed of the phrasings and layouts")
    e.add_argument("--quiet", action="store_true", help="no progress lines")
    add_robustness_arguments(e)
    add_serve_arguments(e, flag=True)
    e.set_defaults(func=cmd_eval)

    r = sub.add_parser("report", help="rebuild summary, table, plots and report.html of a run folder")
    r.add_argument("out")
    r.add_argument("--compare-paper", action="store_true",
                   help="add the table beside the paper's figures (a run on QuARC v1 with the paper's planners)")
    r.set_defaults(func=cmd_report)

    b = bench_sub.add_parser("loop", help="the harness's own cost per planning step, with a zero-latency replayed model")
    b.add_argument("--json", default="-", type=output_file, help="output path or - (default)")
    b.add_argument("--sim", default="mujoco", choices=WORLDS.names())
    b.add_argument("--physics", default="fast", choices=["fast", "full"])
    b.add_argument("--image-size", default=PAPER_IMAGE_SIZE, type=image_size, help="default 1920x1080")
    b.add_argument("--planner", default="cot-sc-sa")
    b.add_argument("--tasks", default="quarc")
    b.add_argument("--episodes", type=positive_int, default=5, help="one task of each category, this many in all")
    b.set_defaults(func=cmd_bench_loop)

    w = bench_sub.add_parser("sweep", help="episodes per minute against a loopback model server of fixed latency, "
                             "against what the latency alone allows")
    w.add_argument("--json", default="-", type=output_file, help="output path or - (default)")
    w.add_argument("--latency", type=positive_float, default=2.0, help="seconds the server takes per answer (default 2)")
    w.add_argument("--concurrency", type=positive_int_list, default=[32], metavar="K[,K...]",
                   help="episodes in flight per worker, or several levels, one sweep each (32,64,128,256; default 32)")
    w.add_argument("--max-rss-gb", type=positive_float, default=16.0,
                   help="stop a level whose resident memory passes this (or would, by the level before; default 16)")
    w.add_argument("--workers", type=positive_int, default=1, help="worker processes (default 1)")
    w.add_argument("--planner", default="cot-sc-sa")
    w.add_argument("--tasks", default="quarc")
    w.add_argument("--limit", type=positive_int, help="at most N tasks per category (default: all)")
    w.add_argument("--sim", default="mujoco", choices=WORLDS.names())
    w.add_argument("--physics", default="fast", choices=["fast", "full"])
    w.add_argument("--image-size", default=(960, 540), type=image_size, help="observation image WxH, or none")
    w.set_defaults(func=cmd_bench_sweep)
    bf = bench_sub.add_parser("files", help="the cost of a run folder's lock and of whole-or-nothing file writes")
    bf.add_argument("--json", default="-", type=output_file, help="output path or - (default)")
    bf.add_argument("--repeats", type=positive_int, default=200, help="times each is measured (the median is given)")
    bf.add_argument("--dir", default=None, help="folder on the file system to measure (default: the temp folder)")
    bf.set_defaults(func=cmd_bench_files)
    bp = bench_sub.add_parser("planners", help="every model planner with scripted models (reference / typical mistake)")
    bp.add_argument("--json", default="-", type=output_file, help="output path or - (default)")
    bp.add_argument("--tasks", default="quarc-plus")
    bp.add_argument("--limit", type=positive_int, help="only the first N tasks")
    bp.set_defaults(func=cmd_bench_planners)

    q = sub.add_parser("demo", help="run the offline demo")
    q.add_argument("--out", default="runs/demo", type=output_dir, help="folder for the demo's results")
    q.add_argument("--model", default="local", help="model for the closed-loop part (default: the embedded one)")
    q.add_argument("--sim", choices=WORLDS.names(), help="world (default: mujoco when installed)")
    q.add_argument("--fresh", action="store_true", help="start over instead of reusing runs/demo")
    q.set_defaults(func=cmd_demo)


def apply_preset(args) -> None:
    """``--preset NAME`` fills in its settings: the task source and the model when not given
    (``--model`` may name another model: the table says which), the planners when not given (a
    subset of its planners may be given). A setting given with another value than the preset's,
    a planner or a source outside it, is refused: the run would not be the preset's."""
    name = getattr(args, "preset", None)
    if args.tasks is None:
        args.tasks = PRESETS[name]["tasks"] if name else "quarc"
    if args.model is None:
        args.model = PRESETS[name]["model"] if name else "local"
    if not name:
        return
    p = PRESETS[name]
    if args.tasks != p["tasks"] and not is_v1_source(args.tasks):
        raise QuarcError(f"--preset {name} runs on {p['tasks']} (or a folder of its original files), not --tasks "
                         f"{args.tasks}")
    other = [x for x in args.planners or [] if x not in p["planners"]]
    if other:
        raise QuarcError(f"--preset {name} runs the planners {', '.join(p['planners'])} (or some of them), not "
                         f"{', '.join(other)}")
    args.planners = args.planners or list(p["planners"])
    for flag, key, shown in (("--temperature", "temperature", lambda v: f"{v:g}"),
                             ("--max-replans", "max_replans", str),
                             ("--image-size", "image_size", lambda v: "none" if v is None else f"{v[0]}x{v[1]}")):
        if getattr(args, key) != p[key]:
            raise QuarcError(f"--preset {name} uses {flag} {shown(p[key])} (the paper's); {flag} "
                             f"{shown(getattr(args, key))} is another setting: leave it out, or run without --preset")


def config_from_args(args) -> EvalConfig:
    apply_preset(args)
    return EvalConfig(
        tasks=args.tasks, planners=args.planners or ["cot-sc-sa"], model=args.model, base_url=args.base_url,
        model_options=_with_limits(model_options(args), args),
        categories=args.categories, task_ids=args.task_ids, limit=args.limit, seeds=args.seeds, workers=args.workers,
        concurrency=args.concurrency,
        backend=args.backend, ray_address=args.ray_address, out=args.out, resume=args.resume, retry_errors=args.retry_errors, sim=args.sim,
        physics=args.physics, image_size=args.image_size, video=args.video, temperature=args.temperature,
        max_tokens=args.max_tokens, constrain={"auto": None, "on": True, "off": False}[args.constrain],
        knowledge={"auto": None, "on": True, "off": False}[args.knowledge],
        cache=args.cache, cache_path=args.cache_path or str(default_cache_path()), max_replans=args.max_replans, samples=args.samples,
        progress=not args.quiet, stop_after_unreachable=args.stop_after_unreachable,
        faults=parse_faults(args.faults), perturb=parse_perturbations(args.perturb),
        paraphrases=args.paraphrases, jitter=args.jitter, variant_seed=args.variant_seed,
        preset=getattr(args, "preset", None),
    )


def _with_limits(opts: dict, args) -> dict:
    """``--rpm``/``--tpm`` are options of the model's limiter (checked with the model's options)."""
    for k in ("rpm", "tpm"):
        if getattr(args, k, None) is not None:
            opts[k] = getattr(args, k)
    return opts


def cmd_eval(args) -> int:
    cfg = config_from_args(args)
    check_config(cfg)  # before a server starts for it
    if args.serve:
        return serve_eval(cfg, args.host, args.port, args.allow_remote)
    people = [p for p in cfg.planners if needs_person(p)]
    if people:
        raise QuarcError(f"the planner {people[0]!r} needs a person at the web app: add --serve (or use quarc play)")
    summary = run_eval(cfg, log=lambda m: print(m, file=sys.stderr))
    print_tables(summary, cfg)
    print(f"\nresults: {cfg.out}/results.jsonl\nreport:  {summary['report']}")
    return _exit_code(summary, lambda m: print(m, file=sys.stderr))


def _exit_code(summary: dict, say) -> int:
    """0 when every episode ran and was judged; 1 when some ended in errors or were not run."""
    errors = sum(v.get("errors", 0) for v in summary["planners"].values())
    rc = 0
    if errors:
        say(f"quarc: {errors} episode(s) ended in errors (not scored; see their 'error'); "
            "--resume --retry-errors runs them again")
        rc = 1
    if summary.get("not_run"):
        say(f"quarc: {summary['not_run']} episode(s) not run; --resume continues")
        rc = 1
    return rc


def cmd_report(args) -> int:
    out = Path(args.out)
    say = lambda m: print(m, file=sys.stderr)  # noqa: E731
    read_run_record(out)  # a folder that holds no run is refused before it is locked (or made)
    with run_lock(out, "report"):  # the report is written into the run: not while a run writes it
        return _report(out, say, args.compare_paper)


def _report(out: Path, say, compare_paper: bool = False) -> int:
    rec, rc_cfg = read_run_record(out)
    cfg = EvalConfig(**rc_cfg.model_dump())
    rows = read_results(out / "results.jsonl", expected=_episodes_or_none(cfg, say))
    for w in rows.warnings:  # the same lines --resume reports (and sets aside)
        say(f"warning: {w}")
    summary = write_outputs(cfg, rows, out, log=say, compare_paper=compare_paper)
    summary["not_run"] = max(0, rec.episodes - len(rows))
    print_tables(summary, cfg)
    print(f"\nreport:  {summary['report']}")
    rc = _exit_code(summary, say)
    return 1 if rows.warnings else rc


def _episodes_or_none(cfg, say):
    try:
        return run_episodes(cfg)
    except QuarcError as e:  # the task source moved: the rows are read without that check
        say(f"warning: cannot read the run's tasks ({e}); rows are not checked against its episodes")
        return None


def _print_json(res: dict, path: str) -> None:
    """A bench's result as JSON on stdout, and also in ``path`` unless it is ``-``."""
    text = json.dumps(res, indent=1)
    if path != "-":
        with open_output(path) as f:
            f.write(text + "\n")
    print(text)


def cmd_bench_planners(args) -> int:
    from quarc.apps.bench_planners import bench_planners  # the generators' checks: only for this command

    res = bench_planners(tasks=args.tasks, limit=args.limit)
    _print_json(res, args.json)
    return 0


def cmd_bench_files(args) -> int:
    _print_json(bench_files(repeats=args.repeats, directory=args.dir), args.json)
    return 0


def cmd_bench_loop(args) -> int:
    res = bench_loop(sim=args.sim, physics=args.physics, image_size=args.image_size, planner=args.planner,
                     tasks=args.tasks, episodes=args.episodes)
    _print_json(res, args.json)
    return 0


def cmd_bench_sweep(args) -> int:
    from quarc.apps.bench_sweep import bench_sweep_levels  # starts a server process; only for this command

    if args.physics != "fast" and not takes_setting(args.sim, "physics"):
        raise QuarcError(f"--physics {args.physics} is a MuJoCo setting; the {args.sim} world takes no physics setting")
    res = bench_sweep_levels(args.concurrency, max_rss_mb=args.max_rss_gb * 1024, latency_s=args.latency,
                             workers=args.workers, planner=args.planner, tasks=args.tasks, limit=args.limit, sim=args.sim,
                             physics=args.physics, image_size=args.image_size,
                             log=lambda m: print(m, file=sys.stderr, flush=True))
    _print_json(res, args.json)
    return 0


def cmd_demo(args) -> int:
    return run_demo(out=args.out, model=args.model, sim=args.sim, resume=not args.fresh)
