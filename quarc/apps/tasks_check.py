"""``quarc tasks check``: is every task of a source decidable from what the planner is given?

The checks are :data:`quarc.world.perceptible.CHECKS` (``quantity``: an amount a bowl is named by
shows in the image at the run's size, measured in MuJoCo; ``viewpoint``: no left or right without
whose; ``facts``: the scene facts a task needs are stated in its suite's knowledge). Per source it
prints, for each check, how many tasks it applies to and how many pass, then every task that fails
with the check and the reason, and the tasks that cannot be used at all (invalid). Exit 0 when
every task passes, 1 when some fail or are invalid (2: bad input).
"""

from __future__ import annotations

import json
import sys

from quarc.apps.argtypes import image_size, non_negative_int, output_file
from quarc.apps.output import open_output
from quarc.suites import load_tasks
from quarc.world.perceptible import CHECKS, DEFAULT_SIZE, amount_references, needed_facts

#: Which tasks a check applies to (the others pass it trivially and are not counted).
APPLIES = {
    "quantity": lambda t: bool(amount_references(t)),
    "viewpoint": lambda t: True,
    "facts": lambda t: bool(needed_facts(t)),
}
WHAT = {"quantity": "name a bowl by its amount", "viewpoint": "instructions", "facts": "need a scene fact"}


def check_source(src: str, checks, size: tuple[int, int] | None, seed: int = 0) -> dict:
    """The report of one task source: counts per check and the failing tasks."""
    ts = load_tasks(src, seed=seed)
    counts = {c: {"applies": 0, "pass": 0, "fail": 0} for c in checks}
    failures = []
    for t in ts.tasks:
        for c in checks:
            if not APPLIES[c](t):
                continue
            counts[c]["applies"] += 1
            if c != "quantity":
                why = CHECKS[c](t)
            elif size is None:
                why = "the run sends no image (--image-size none), so no amount can be seen"
            else:
                why = CHECKS[c](t, size)
            if why:
                counts[c]["fail"] += 1
                failures.append({"task": t.id, "check": c, "reason": why})
            else:
                counts[c]["pass"] += 1
    failing = sorted({f["task"] for f in failures})
    return {"source": ts.source, "version": ts.version, "tasks": len(ts.tasks), "invalid": len(ts.invalid),
            "image_size": list(size) if size else None, "checks": counts, "failing_tasks": len(failing), "failures": failures,
            "invalid_tasks": [{"task": i.id, "error": i.error} for i in ts.invalid]}


def _print(rep: dict, out) -> None:
    v = f", version {rep['version']}" if rep["version"] is not None else ""
    inv = f" ({rep['invalid']} invalid, not checked)" if rep["invalid"] else ""
    ok = rep["tasks"] - rep["failing_tasks"]
    size = rep["image_size"]
    out.write(f"{rep['source']}{v}: {rep['tasks']} tasks{inv}, {ok} pass every check, {rep['failing_tasks']} fail "
              f"(images {f'{size[0]}x{size[1]}' if size else 'none'})\n")
    for c, n in rep["checks"].items():
        out.write(f"  {c:10s} {n['applies']:3d} {WHAT[c]}: {n['pass']} pass, {n['fail']} fail\n")
    for f in rep["failures"]:
        out.write(f"  FAIL {f['task']:26s} {f['check']}: {f['reason']}\n")
    for i in rep["invalid_tasks"]:
        out.write(f"  INVALID {i['task']:23s} {i['error']}\n")


def cmd_tasks_check(args) -> int:
    checks = list(dict.fromkeys(args.check or CHECKS))
    size = args.image_size
    reports = [check_source(src, checks, size, args.seed) for src in (args.tasks or ["quarc", "quarc-plus"])]
    with open_output(args.json) if args.json else _stdout() as out:
        for rep in reports:
            if args.json:
                out.write(json.dumps(rep) + "\n")
            else:
                _print(rep, out)
    return 1 if any(r["failing_tasks"] or r["invalid"] for r in reports) else 0


class _stdout:
    def __enter__(self):
        return sys.stdout

    def __exit__(self, *exc):
        sys.stdout.flush()
        return False


def add_check_parser(tsub) -> None:
    q = tsub.add_parser("check", help="is every task decidable from what the planner is given (amounts the image "
                                      "shows, whose left, scene facts stated)")
    q.add_argument("--tasks", action="append",
                   help="suite name, task file or folder (repeatable; default: the built-in suites quarc and quarc-plus)")
    q.add_argument("--seed", type=non_negative_int, default=0, help="seed for positions given as [min, max] ranges")
    q.add_argument("--check", action="append", choices=list(CHECKS),
                   help="only this check (repeatable; default: all)")
    q.add_argument("--image-size", type=image_size, default=DEFAULT_SIZE,
                   help="the run's observation image WxH, where amounts must show (default 1920x1080)")
    q.add_argument("--json", type=output_file, help="one JSON report per source into this file, or - for stdout")
    q.set_defaults(func=cmd_tasks_check)
