"""``make demo``: the whole loop offline, with no key and no network.

1. The paper's method (``cot-sc-sa``) and a baseline (``naive-llm``) on one task of each category
   of the built-in suite (the one with the shortest reference answer, to keep the demo short),
   closed loop, on the embedded model (Gemma 3 270M, text only: a tiny model, expect it to plan
   badly; the point is the loop, the traces and the judge). Answers are capped at
   ``DEMO_MAX_TOKENS`` tokens: a full-sequence answer then holds the next five or so steps,
   which is what the vote and the buffer use first.
   The episodes run in ``workers`` processes, each with its share of the CPUs for llama.cpp:
   two one-thread models keep two cores busier than one two-thread model, whose threads wait
   for each other at every layer and idle while the episode simulates and renders.
2. The ``oracle`` on the whole built-in suite.
It prints both tables and the paths of the reports.
"""

from __future__ import annotations

import shutil
import sys
import time
from pathlib import Path

from quarc.errors import QuarcError
from quarc.eval.runner import EvalConfig, run_eval
from quarc.eval.table import markdown
from quarc.suites import load_tasks
from quarc.tasks.model import TABLE_ORDER
from quarc.world.worlds import WORLDS

#: token budget per answer in the demo (a full sequence of 14 steps takes about 250 tokens)
DEMO_MAX_TOKENS = 96


def demo_tasks(source: str = "quarc") -> list[str]:
    """One task id per category: the shortest reference answer, the first such task on ties."""
    ts = load_tasks(source)
    picked = []
    for cat in TABLE_ORDER:
        tasks = [t for t in ts.tasks if t.category == cat]
        if tasks:
            picked.append(min(tasks, key=lambda t: len(t.answer)).id)
    return picked


def _sim() -> str:
    """MuJoCo when it is installed (its world loads), else the symbolic world."""
    try:
        WORLDS.load("mujoco")
        return "mujoco"
    except QuarcError:
        return "symbolic"


def _clear_run(folder: Path) -> None:
    """Remove a run folder of the demo; only one that holds a quarc run (its config.json)."""
    if not folder.exists() or not any(folder.iterdir()):
        return
    if not (folder / "config.json").is_file():
        raise QuarcError(f"--fresh: {folder} holds no quarc run; not removing it")
    shutil.rmtree(folder)


def run_demo(out: str | Path = "runs/demo", model: str = "local", planners=("cot-sc-sa", "naive-llm"),
             sim: str | None = None, workers: int = 2, resume: bool = True) -> int:
    out = Path(out)
    sim = sim or _sim()
    log = lambda m: print(m, file=sys.stderr)  # noqa: E731
    t0 = time.perf_counter()
    print(f"quarc demo: {', '.join(planners)} on one task per category (model {model}), "
          f"then the oracle on all 150 tasks; world: {sim}\n", flush=True)
    if not resume:  # --fresh: the demo's own runs start over (a folder that holds no run is refused)
        for sub in ("model", "oracle"):
            _clear_run(out / sub)
    common = dict(tasks="quarc", sim=sim, physics="fast", cache="readwrite", cache_path=str(out / "cache.sqlite"))
    model_cfg = EvalConfig(planners=list(planners), model=model, task_ids=demo_tasks(), out=str(out / "model"),
                           max_replans=2, max_tokens=DEMO_MAX_TOKENS, workers=workers,
                           resume=resume and (out / "model" / "config.json").exists(), image_size=(960, 540),
                           **common)
    s1 = run_eval(model_cfg, log=log)
    oracle_cfg = EvalConfig(planners=["oracle"], out=str(out / "oracle"), workers=workers, image_size=None,
                            resume=resume and (out / "oracle" / "config.json").exists(), **common)
    s2 = run_eval(oracle_cfg, log=log)
    print("\nClosed loop on the embedded model (one task per category):\n")
    print(markdown(s1["table"]))
    for p, v in s1["planners"].items():
        print(f"  {p}: {v['model_calls']} model calls, {v['calls_per_step']} per step, {v['tokens']} tokens, "
              f"{v['replans']} replans, {v['discrepancies']} discrepancies")
    print("\nOracle on the built-in suite:\n")
    print(markdown(s2["table"]))
    print(f"\nreports: {s1['report']}\n         {s2['report']}")
    print(f"({time.perf_counter() - t0:.0f} s)")
    return 0
