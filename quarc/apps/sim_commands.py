"""Commands of the simulation: ``quarc render`` and ``quarc bench sim``.

Nothing heavy is imported here: the commands import MuJoCo when they run.
"""

from __future__ import annotations

import json
import sys

from quarc.apps.argtypes import frame_size, non_negative_int, output_file, positive_int, side
from quarc.apps.output import open_output
from quarc.errors import QuarcError


def _plan(text: str | None) -> list[str] | None:
    if text is None:
        return None
    t = text.strip()
    if t.startswith("["):
        try:
            plan = json.loads(t)
        except json.JSONDecodeError as e:
            raise QuarcError(f"--plan is not a JSON list of skills: {e.msg}") from None
        return [str(s) for s in plan]
    return [s.strip() for s in t.split(",") if s.strip()]


def cmd_render(args) -> int:
    from quarc.apps.render_task import render_task  # MuJoCo, only when the command runs

    res = render_task(args.tasks, args.task, args.out, plan=_plan(args.plan), steps=args.steps, width=args.width,
                      height=args.height, physics=args.physics, video=args.video, seed=args.seed)
    for line in res["log"]:
        print(line, file=sys.stderr)
    print(f"wrote {res['image']}" + (f" and {res['video']}" if res.get("video") else ""), file=sys.stderr)
    return 0


def cmd_bench_sim(args) -> int:
    from quarc.apps.bench_sim import bench_sim  # MuJoCo, only when the command runs

    out = bench_sim(tasks=args.tasks, per_category=args.per_category, frames=args.frames,
                    modes=tuple(args.modes.split(",")), log=lambda m: print(m, file=sys.stderr),
                    all_references=args.all_references, frame_size=args.frame_size, workers=args.workers)
    with open_output(args.json) as f:
        f.write(json.dumps(out, indent=2) + "\n")
    if args.json != "-":
        print(f"wrote {args.json}", file=sys.stderr)
    return 0


def add_parsers(sub, bench_sub) -> None:
    r = sub.add_parser("render", help="render a task's scene (initial, or after a plan) to a PNG, optionally a video")
    r.add_argument("--tasks", default="quarc",
                   help="suite name (quarc, quarc-plus, quarc-v1 once fetched), task file or folder (default: quarc)")
    r.add_argument("--seed", type=non_negative_int, default=0, help="seed for positions given as [min, max] ranges")
    r.add_argument("--task", required=True, help="task id, e.g. obstacles/19")
    r.add_argument("--out", required=True, type=output_file, help="output PNG")
    g = r.add_mutually_exclusive_group()
    g.add_argument("--plan", help="skills to execute first: comma-separated or a JSON list")
    g.add_argument("--steps", type=non_negative_int, help="execute the first N steps of the reference answer first")
    r.add_argument("--width", type=side, default=1920)
    r.add_argument("--height", type=side, default=1080)
    r.add_argument("--physics", default="fast", choices=["fast", "full"])
    r.add_argument("--video", type=output_file, help="also record the executed steps into this mp4")
    r.set_defaults(func=cmd_render)

    b = bench_sub.add_parser("sim", help="simulation speed per physics mode: real-time factor, ms per skill, ms per frame")
    b.add_argument("--json", required=True, type=output_file, help="output JSON path, or - for stdout")
    b.add_argument("--tasks", default="quarc", help="task source (default: the built-in suite)")
    b.add_argument("--per-category", type=positive_int, default=1, help="reference answers replayed per category and mode")
    b.add_argument("--frames", type=positive_int, default=10, help="frames rendered per resolution")
    b.add_argument("--modes", default="fast,full", help="physics modes, comma-separated")
    b.add_argument("--all-references", metavar="SRC",
                   help="also replay every reference answer of SRC in fast mode with a frame per step")
    b.add_argument("--frame-size", type=frame_size, default=(960, 540), metavar="WxH",
                   help="frame size of --all-references (default 960x540)")
    b.add_argument("--workers", type=positive_int, default=1, help="processes for --all-references (default 1)")
    b.set_defaults(func=cmd_bench_sim)
