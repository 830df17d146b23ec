"""``quarc faults`` and ``quarc perturbations``: what ``--faults`` and ``--perturb`` can inject."""

from __future__ import annotations

import json

from quarc.world.faults import FAULTS
from quarc.world.perception import PERTURBATIONS


def add_parsers(sub, bench_sub) -> None:
    f = sub.add_parser("faults", help="the execution faults of --faults NAME[=P]")
    f.add_argument("--json", action="store_true", help="as JSON")
    f.set_defaults(func=cmd_faults)
    p = sub.add_parser("perturbations", help="the perception perturbations of --perturb NAME[=P]")
    p.add_argument("--json", action="store_true", help="as JSON")
    p.set_defaults(func=cmd_perturbations)


def _show(rows: list[dict], as_json: bool, header: str, entry) -> int:
    """``rows`` as JSON, or ``header`` and each row as ``entry(row)`` gives it."""
    if as_json:
        print(json.dumps(rows, indent=2))
        return 0
    print(header + "\n")
    for r in rows:
        print(entry(r))
    return 0


def cmd_faults(args) -> int:
    rows = [{"name": f.name, "skill": f.skill, "meaning": f.meaning, "parameter": "P: probability per chance (0..1)",
             "default": f.default, "recovery": f.recovery, "recovery_steps": f.recovery_steps} for f in FAULTS.values()]
    return _show(rows, args.json,
                 "quarc eval --faults NAME[=P] ...: a fault strikes a feasible execution of its skill with probability P,\n"
                 "at most once per episode; its recovery steps are added to the step budget. Off unless given.",
                 lambda r: f"{r['name']:12s} {r['skill']} (P default {r['default']}; budget +{r['recovery_steps']})\n"
                           f"             {r['meaning']}\n             recovery: {r['recovery']}")


def cmd_perturbations(args) -> int:
    rows = [{"name": p.name, "meaning": p.meaning, "parameter": "P: probability per episode (0..1)",
             "default": p.default} for p in PERTURBATIONS.values()]
    return _show(rows, args.json,
                 "quarc eval --perturb NAME[=P] ...: the planner's object list is wrong in an episode with probability P;\n"
                 "the image, the skills and the judge see the real scene. Off unless given.",
                 lambda r: f"{r['name']:14s} (P default {r['default']}) {r['meaning']}")
