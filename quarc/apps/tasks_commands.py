"""``quarc tasks list|show|generate|fetch``, ``quarc replay`` and ``quarc planners``."""

from __future__ import annotations

import json
import sys

from quarc import __version__
from quarc.apps.argtypes import non_negative_int, output_dir, output_file, positive_float, positive_int
from quarc.apps.fetch_tasks import BASE_URL_ENV, fetch
from quarc.suites.generator import SUITE_VERSION, generate
from quarc.suites.plus_generator import PLUS_VERSION, generate_plus
from quarc.apps.output import open_output
from quarc.apps.tasks_check import add_check_parser
from quarc.errors import UnknownNameError
from quarc.eval.replay import read_plans, replay, result_row
from quarc.eval.rows import invalid_row, row_line
from quarc.planners import describe, names
from quarc.planners.oracle import search
from quarc.strict import did_you_mean
from quarc.suites import load_tasks
from quarc.tasks.sources import dump_suite
from quarc.world.amounts import budget_problem
from quarc.world.goal import goal_for
from quarc.world.perceptible import SCENE_FACTS
from quarc.world.layout import DEFAULT_LAYOUT
from quarc.world.predicates import evaluate
from quarc.world.state import initial_state
from quarc.world.worlds import WORLDS


def _load(args):
    return load_tasks(args.tasks, seed=getattr(args, "seed", 0) or 0)


# --- tasks ----------------------------------------------------------------------------------
def cmd_tasks_list(args) -> int:
    ts = _load(args)
    if args.json:
        for t in ts.tasks:
            print(json.dumps({"task": t.id, "category": t.category.title, "instruction": t.instruction,
                              "reference_steps": t.reference_steps, "bowls": len(t.bowls), "notes": list(t.notes)}))
        for inv in ts.invalid:
            print(json.dumps({"task": inv.id, "invalid": True, "error": inv.error}))
        return 0
    for t in ts.tasks:
        flag = " *" if t.notes else ""
        print(f"{t.id:26s} {t.category.title:22s} {t.reference_steps:2d} steps  {t.instruction}{flag}")
    for inv in ts.invalid:
        print(f"{inv.id:26s} INVALID: {inv.error}")
    print(f"\n{len(ts.tasks)} tasks from {ts.source}" + (f", {len(ts.invalid)} invalid" if ts.invalid else "")
          + (" (* = normalised on reading; see 'quarc tasks show')" if any(t.notes for t in ts.tasks) else ""))
    return 0


def _show(t, layout) -> dict:
    goal = goal_for(t, layout)
    s0 = initial_state(t)
    plan = search(s0, goal, t.colors, t.reference_steps + 3, layout)
    return {
        "task": t.id, "category": t.category.title, "instruction": t.instruction,
        "objects": t.object_list(),
        "bowls": [{"color": b.color, "x": round(b.x, 3), "y": round(b.y, 3), "food": b.food_label, "amount": b.amount}
                  for b in t.bowls],
        "answer": list(t.answer), "reference_steps": t.reference_steps,
        "goal": goal.to_dict(), "oracle_plan": plan, "predicates": evaluate(s0, layout),
        "notes": list(t.notes) + [f"unfair budget: {w}" for w in [budget_problem(t)] if w],
    }


def cmd_tasks_show(args) -> int:
    ts = _load(args)
    chosen = [ts.get(i) for i in args.ids] if args.ids else ts.tasks
    if not args.ids:  # a folder's invalid tasks are shown too, never left out without a word
        for inv in ts.invalid:
            if args.json:
                print(json.dumps({"task": inv.id, "invalid": True, "error": inv.error, "source": inv.source}))
            else:
                print(f"{inv.id}  INVALID ({inv.source or ts.source})\n  {inv.error}\n")
    for t in chosen:
        d = _show(t, DEFAULT_LAYOUT)
        if args.json:
            print(json.dumps(d))
            continue
        print(f"{d['task']}  [{d['category']}]\n  instruction: {d['instruction']}")
        for b in d["bowls"]:
            print(f"  {b['color']:>7s} bowl at x={b['x']:.3f} y={b['y']:+.3f}  {b['food']}" + (f" ({b['amount']} balls)" if b["amount"] else ""))
        print(f"  reference ({d['reference_steps']} steps): {' '.join(d['answer'])}")
        plan = d["oracle_plan"]
        print(f"  oracle ({len(plan) if plan else '-'} steps): {' '.join(plan) if plan else 'no plan'}")
        g = d["goal"]
        goal = [f"{s['count']}x {s['topping']}: {s['source']} -> {s['target']}" for s in g["scoops"]]
        if g["dumbwaiter"]:
            goal.append(f"{g['dumbwaiter']} bowl in the dumbwaiter" + (", started" if g["started"] else ""))
        amount = "open" if g["named_count"] is None else f"{g['named_count']} named"
        print(f"  goal: {'; '.join(goal) or 'nothing'} (amount {amount})")
        for n in d["notes"] + g["notes"]:
            print(f"  note: {n}")
        print()
    if ts.invalid and not args.ids and not args.json:
        print(f"{len(chosen)} tasks from {ts.source}, {len(ts.invalid)} invalid (listed first)")
    return 0


def cmd_tasks_generate(args) -> int:
    info = {"seed": args.seed, "per_category": args.per_category, "quarc": __version__}
    if args.tier == "plus":
        tasks = generate_plus(seed=args.seed, per_category=args.per_category)
        meta = {"version": PLUS_VERSION, "generator": {**info, "tier": "plus"}}
    else:  # the quarc tier's files stay as they were (no tier key)
        tasks = generate(seed=args.seed, per_category=args.per_category)
        meta = {"version": SUITE_VERSION, "generator": info}
    meta["knowledge"] = dict(SCENE_FACTS)  # what the planner is told and the image cannot show
    text = dump_suite(tasks, args.name, meta)
    with open_output(args.out) as f:
        f.write(text)
    if args.out != "-":
        print(f"wrote {len(tasks)} tasks to {args.out}", file=sys.stderr)
    return 0


def cmd_tasks_fetch(args) -> int:
    fetch(args.name, base_url=args.base_url, source=args.source, timeout=args.timeout,
          log=lambda m: print(m, file=sys.stderr))
    return 0


# --- replay ---------------------------------------------------------------------------------
def cmd_replay(args) -> int:
    ts = _load(args)
    invalid = {i.id: i.error for i in ts.invalid}
    if args.plans == "reference":
        entries = [(t.id, list(t.answer)) for t in ts.tasks] + [(i, None) for i in invalid]
    else:
        entries = [(e.task, list(e.plan)) for e in read_plans(args.plans)]
    if args.task:
        named = {e[0] for e in entries} | {t.id for t in ts.tasks} | set(invalid)
        for tid in args.task:  # a misspelt id is an error, not an empty selection
            if tid not in named:
                raise UnknownNameError("task", tid, sorted(named))
        entries = [e for e in entries if e[0] in set(args.task)]
    by_id = {t.id: t for t in ts.tasks}
    n_ok = n_run = 0
    with open_output(args.json) as out:
        for tid, plan in entries:
            if tid in invalid or tid not in by_id:
                err = invalid.get(tid) or f"no task {tid!r} in {ts.source}{did_you_mean(tid, by_id)}"
                row, kind = invalid_row(tid, err), "invalid"
            else:
                ep, notes = replay(by_id[tid], plan, sim=args.sim, settings={"physics": args.physics})
                row, kind = result_row(ep, notes), "replay"
                n_run += 1
                n_ok += row["success"]
            out.write(row_line(row, kind))
            out.flush()
    msg = f"replayed {n_run} plan(s) on {ts.source} in the {args.sim} world: {n_ok} succeeded, {n_run - n_ok} failed"
    if len(entries) - n_run:
        msg += f", {len(entries) - n_run} invalid"
    print(msg, file=sys.stderr)
    return 0


# --- planners -------------------------------------------------------------------------------
def cmd_planners(args) -> int:
    for n in names():
        print(f"{n:12s} {describe(n)}")
    return 0


def cmd_bench_readers(args) -> int:
    from quarc.apps.bench_readers import bench_readers  # only for this command

    res = bench_readers(args.tasks or ["quarc", "quarc-plus"], args.repeat)
    for src, r in res["sources"].items():
        print(f"{src}: {r['tasks']} tasks, {r['bytes']:,} bytes: read and validated {r['parse']['best_ms']} ms "
              f"(median {r['parse']['median_ms']}), load_tasks {r['load_tasks']['best_ms']} ms "
              f"(median {r['load_tasks']['median_ms']})", file=sys.stderr)
    b = res["billion_laughs"]
    print(f"billion laughs ({b['levels']} levels): refused in {b['refused_ms']} ms, peak {b['peak_kb']} kB",
          file=sys.stderr)
    with open_output(args.json) as f:
        f.write(json.dumps(res, indent=1) + "\n")
    return 0


def add_parsers(sub, bench_sub) -> None:
    def tasks_arg(q):
        q.add_argument("--tasks", default="quarc",
                       help="suite name (quarc, quarc-plus, quarc-v1 once fetched), task file or folder (default: quarc)")
        q.add_argument("--seed", type=non_negative_int, default=0, help="seed for positions given as [min, max] ranges")

    t = sub.add_parser("tasks", help="list, show, generate or fetch tasks")
    tsub = t.add_subparsers(dest="tasks_command", required=True)
    q = tsub.add_parser("list", help="one line per task")
    tasks_arg(q)
    q.add_argument("--json", action="store_true", help="one JSON object per line")
    q.set_defaults(func=cmd_tasks_list)
    q = tsub.add_parser("show", help="bowls, answer, goal, oracle plan and notes of tasks")
    tasks_arg(q)
    q.add_argument("ids", nargs="*", help="task ids (default: all)")
    q.add_argument("--json", action="store_true")
    q.set_defaults(func=cmd_tasks_show)
    q = tsub.add_parser("generate", help="generate a new verified suite")
    q.add_argument("--seed", type=non_negative_int, default=0)
    q.add_argument("--per-category", type=positive_int, default=30)
    q.add_argument("--tier", default="quarc", choices=["quarc", "plus"],
                   help="quarc: one constraint per task (the built-in suite quarc); plus: the compositional tier "
                        "(quarc-plus), two or more constraints per task, tagged (default: quarc)")
    q.add_argument("--name", default="generated")
    q.add_argument("--out", required=True, type=output_file, help="output file (.json), or - for stdout")
    q.set_defaults(func=cmd_tasks_generate)
    q = tsub.add_parser("fetch", help="fetch task files the project does not ship (quarc-v1: the original QuARC files, "
                                      "GPL-3.0) into $QUARC_DATA_DIR or ~/.cache/quarc, each checked by its SHA-256")
    q.add_argument("name", help="quarc-v1")
    q.add_argument("--from", dest="source", metavar="DIR",
                   help="copy them from a clone you have (its root or the files' folder) instead of downloading")
    q.add_argument("--base-url", default=None,
                   help=f"download from BASE/<file> instead of GitHub's raw files at the pinned commit (or ${BASE_URL_ENV})")
    q.add_argument("--timeout", type=positive_float, default=30.0, help="seconds per request (default 30)")
    q.set_defaults(func=cmd_tasks_fetch)
    add_check_parser(tsub)

    r = sub.add_parser("replay", help="execute plans on tasks and judge them")
    tasks_arg(r)
    r.add_argument("--plans", default="reference", help="'reference' or a JSONL file of {task, plan}")
    r.add_argument("--sim", default="mujoco", choices=WORLDS.names(), help="world to execute in (default: mujoco)")
    r.add_argument("--physics", default="fast", choices=["fast", "full"], help="MuJoCo physics mode")
    r.add_argument("--task", action="append", help="only this task id (repeatable)")
    r.add_argument("--json", default="-", type=output_file, help="output JSONL path, or - for stdout (default)")
    r.set_defaults(func=cmd_replay)

    q = sub.add_parser("planners", help="list the registered planners")
    q.set_defaults(func=cmd_planners)

    b = bench_sub.add_parser("readers", help="the cost of reading task sources, and of refusing a YAML alias bomb")
    b.add_argument("--tasks", action="append", help="a task source (repeatable; default: quarc and quarc-plus)")
    b.add_argument("--repeat", type=positive_int, default=5, help="timed reads per source (default 5)")
    b.add_argument("--json", default="-", type=output_file, help="output JSON path, or - for stdout (default)")
    b.set_defaults(func=cmd_bench_readers)
