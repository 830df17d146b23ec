"""``quarc eval``, ``quarc report``, ``quarc demo`` and ``quarc bench loop``."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Literal, get_args, get_origin
from pathlib import Path

from quarc.apps.argtypes import (add_robustness_arguments, image_size, non_negative_int, output_dir, output_file,
                                 positive_float, positive_int, positive_int_list, slots_setting, temperature,
                                 variant_count, worlds_setting)
from quarc.apps.bench_files import bench_files
from quarc.apps.bench_loop import bench_loop
from quarc.apps.demo import run_demo
from quarc.apps.models_commands import add_model_arguments, model_options
from quarc.apps.output import open_output, print_tables
from quarc.apps.web.commands import add_serve_arguments, serve_eval
from quarc.errors import QuarcError
from quarc.eval.paper import PRESETS, is_v1_source
from quarc.eval.pool import MODES as POOL_MODES
from quarc.eval.lock import run_lock
from quarc.eval.results import read_results
from quarc.eval.runconfig import DEFAULT_SERVER_CONCURRENCY, PAPER_IMAGE_SIZE, EvalConfig, check_config, read_run_record
from quarc.eval.runner import run_episodes, run_eval
from quarc.eval.summary import write_outputs
from quarc.models.cache import default_cache_path
from quarc.planners.registry import needs_person
from quarc.world.faults import parse_faults
from quarc.world.perception import parse_perturbations
from quarc.world.worlds import WORLDS, takes_setting


def add_parsers(sub, bench_sub) -> None:
    add_eval_parser(sub)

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
    w.add_argument("--seeds", type=positive_int, default=1,
                   help="run each task N times (seeds 0..N-1: episodes sharing a scene, as with several planners; default 1)")
    w.add_argument("--worlds", type=worlds_setting, metavar="auto|N",
                   help="pool of worlds per worker process for the run ($QUARC_WORLDS; 0: a world per episode; "
                        "default: as the environment says)")
    w.add_argument("--slots", type=slots_setting, metavar="auto|N",
                   help="episodes of a worker process computing at once ($QUARC_SLOTS; auto: one per core; "
                        "0: no limit; default: as the environment says)")
    w.add_argument("--pool", choices=POOL_MODES,
                   help="where a pool's worlds run ($QUARC_POOL; auto: as the world prefers, MuJoCo's in simulator "
                        "processes; default: as the environment says)")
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


def _shown(value) -> str:
    if value is None:
        return "none"
    if isinstance(value, tuple) and len(value) == 2 and all(isinstance(v, int) for v in value):
        return f"{value[0]}x{value[1]}"
    if isinstance(value, (list, tuple)):
        return " ".join(str(v) for v in value)
    return f"{value:g}" if isinstance(value, float) else str(value)


def _choices(name: str):
    """The values the field ``name`` allows, when it is a ``Literal`` (its choices on the command line)."""
    ann = EvalConfig.model_fields[name].annotation
    for t in (ann, *get_args(ann)):
        if get_origin(t) is Literal:
            return list(get_args(t))
    return None


def _run_option(p, flag: str, name: str, help: str = "", shown: str | None = None, **kw) -> None:
    """``flag`` sets the run option ``name`` (a field of :class:`EvalConfig`). Nothing is recorded
    when it is not given (``argparse.SUPPRESS``): the model's default applies and the option is not
    "given" (:meth:`EvalConfig.given`); the help says the model's default."""
    if "choices" not in kw and kw.get("action") not in ("store_true", "append") and _choices(name):
        kw["choices"] = _choices(name)
    if kw.get("action") != "store_true":
        help = f"{help} (default {shown or _shown(EvalConfig.default(name))})".strip()
    p.add_argument(flag, dest=name, default=argparse.SUPPRESS, help=help, **kw)


_SWITCH = {"auto": None, "on": True, "off": False}  # --constrain / --knowledge


def add_eval_parser(sub) -> argparse.ArgumentParser:
    """``quarc eval``: its run options are the fields of :class:`EvalConfig` (defaults and choices
    from the model; a test checks the two agree)."""
    e = sub.add_parser("eval", help="evaluate planners and models on a suite (results, table, report)")
    _run_option(e, "--tasks", "tasks", "suite name (quarc, quarc-plus, quarc-v1 once fetched), task file or folder",
                shown=f"{EvalConfig.default('tasks')}; with --preset paper: {PRESETS['paper']['tasks']}")
    _run_option(e, "--planner", "planners", "planner name (repeatable)", action="append")
    _run_option(e, "--preset", "preset", "paper: the paper's five planners on quarc-v1 with its settings (gpt-4o "
                "unless --model, temperature 0, 5 replans, 1920x1080), and the table beside the paper's figures",
                choices=sorted(PRESETS))
    add_model_arguments(e, default=None, cache_default=EvalConfig.default("cache"))
    _run_option(e, "--categories", "categories", "category keys or names", nargs="+", shown="all")
    _run_option(e, "--task", "task_ids", "only this task id (repeatable)", action="append", shown="all")
    _run_option(e, "--limit", "limit", "at most N tasks per category", type=positive_int, shown="all")
    _run_option(e, "--seeds", "seeds", "seeds (each once)", nargs="+", type=non_negative_int)
    _run_option(e, "--workers", "workers", "episodes run at once", type=positive_int)
    _run_option(e, "--concurrency", "concurrency", "episodes in flight per worker while others wait on a model "
                "server (e.g. 16-32 for an API model)", type=positive_int, metavar="K",
                shown=f"{DEFAULT_SERVER_CONCURRENCY} for a model behind a server, 1 otherwise")
    e.add_argument("--rpm", type=positive_int, default=None, help="at most N requests per minute to the model server, "
                   "shared by every episode of the run (a 429's Retry-After pauses them all)")
    e.add_argument("--tpm", type=positive_int, default=None, help="at most N tokens per minute, likewise")
    _run_option(e, "--backend", "backend", "local processes or a Ray cluster")
    _run_option(e, "--ray-address", "ray_address", "address of an existing Ray cluster", shown="start a local one")
    _run_option(e, "--out", "out", "output folder (new or empty; --resume: a run's)", type=output_dir)
    _run_option(e, "--resume", "resume", "continue an interrupted run in --out", action="store_true")
    _run_option(e, "--retry-errors", "retry_errors", "with --resume: rerun episodes that ended in an error",
                action="store_true")
    _run_option(e, "--sim", "sim", "the world", choices=WORLDS.names())
    _run_option(e, "--physics", "physics", "MuJoCo physics")
    _run_option(e, "--image-size", "image_size", "observation image WxH, or none (the paper's camera)",
                type=image_size)
    _run_option(e, "--video", "video", "record an mp4 of every episode (MuJoCo)", action="store_true")
    _run_option(e, "--temperature", "temperature", type=temperature)
    _run_option(e, "--max-tokens", "max_tokens", type=positive_int, shown="the model's")
    _run_option(e, "--constrain", "constrain", "grammar-constrained answers (auto: on for the embedded model)",
                choices=list(_SWITCH), shown="auto")
    _run_option(e, "--knowledge", "knowledge", "tell model planners the scene facts the task's suite states (staging "
                "spot, door, camera; auto: only cot-sc-sav, the paper's planners keep the paper's prompt)",
                choices=list(_SWITCH), shown="auto")
    _run_option(e, "--max-replans", "max_replans", "replans per step of cot-sc-sa", type=non_negative_int)
    _run_option(e, "--samples", "samples", "samples per step of sc-sample", type=positive_int)
    _run_option(e, "--stop-after-unreachable", "stop_after_unreachable", "stop scheduling episodes after N in a row "
                "could not reach the model (0: never)", type=non_negative_int, metavar="N")
    _run_option(e, "--paraphrases", "paraphrases", "K phrasings per task from the generator's templates (the task's "
                "own first; built-in suites)", type=variant_count, metavar="K")
    _run_option(e, "--jitter", "jitter", "N layouts per task, bowls moved within their constraint's region (the "
                "task's own first)", type=variant_count, metavar="N")
    _run_option(e, "--variant-seed", "variant_seed", "seed of the phrasings and layouts", type=non_negative_int)
    e.add_argument("--quiet", action="store_true", help="no progress lines")
    add_robustness_arguments(e)
    add_serve_arguments(e, flag=True)
    e.set_defaults(func=cmd_eval)
    return e


def apply_preset(args) -> None:
    """``--preset NAME`` fills in its settings: the task source and the model when not given
    (``--model`` may name another model: the table says which), the planners when not given (a
    subset of its planners may be given). A setting given with another value than the preset's,
    a planner or a source outside it, is refused: the run would not be the preset's."""
    name = getattr(args, "preset", None)
    if not name:
        return
    p = PRESETS[name]
    args.tasks = getattr(args, "tasks", p["tasks"])
    args.model = args.model or p["model"]
    if args.tasks != p["tasks"] and not is_v1_source(args.tasks):
        raise QuarcError(f"--preset {name} runs on {p['tasks']} (or a folder of its original files), not --tasks "
                         f"{args.tasks}")
    other = [x for x in getattr(args, "planners", []) if x not in p["planners"]]
    if other:
        raise QuarcError(f"--preset {name} runs the planners {', '.join(p['planners'])} (or some of them), not "
                         f"{', '.join(other)}")
    args.planners = getattr(args, "planners", None) or list(p["planners"])
    for flag, key, shown in (("--temperature", "temperature", lambda v: f"{v:g}"),
                             ("--max-replans", "max_replans", str),
                             ("--image-size", "image_size", lambda v: "none" if v is None else f"{v[0]}x{v[1]}")):
        value = getattr(args, key, EvalConfig.default(key))
        if value != p[key]:
            raise QuarcError(f"--preset {name} uses {flag} {shown(p[key])} (the paper's); {flag} "
                             f"{shown(value)} is another setting: leave it out, or run without --preset")


def config_from_args(args) -> EvalConfig:
    """The run ``quarc eval``'s arguments describe: the options given, the model's defaults for the
    rest (so that :meth:`EvalConfig.given` tells which were given)."""
    apply_preset(args)
    given = {k: v for k, v in vars(args).items() if k in EvalConfig.model_fields}
    for k in ("constrain", "knowledge"):
        if k in given:
            given[k] = _SWITCH[given[k]]
    for k in ("model", "base_url"):  # the model's arguments (shared with quarc models): None when not given
        if given.get(k) is None:
            given.pop(k, None)
    given.update(cache_path=args.cache_path or str(default_cache_path()), progress=not args.quiet,
                 model_options=_with_limits(model_options(args), args), faults=parse_faults(args.faults),
                 perturb=parse_perturbations(args.perturb))
    return EvalConfig(**given)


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
    rec, cfg = read_run_record(out)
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
                             physics=args.physics, image_size=args.image_size, seeds=args.seeds, worlds=args.worlds, slots=args.slots,
                             pool=args.pool,
                             log=lambda m: print(m, file=sys.stderr, flush=True))
    _print_json(res, args.json)
    return 0


def cmd_demo(args) -> int:
    return run_demo(out=args.out, model=args.model, sim=args.sim, resume=not args.fresh)
