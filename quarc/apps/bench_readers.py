"""``quarc bench readers``: what reading a task source costs, and how fast a hostile file is refused.

For each source it times reading and validating its files (``parse_text``, the readers' whole
work on the text: the bounds of :mod:`quarc.tasks.bounded`, the schemas, the v1 repairs) and
``load_tasks`` (that plus the judge's check of every reference answer), best and median of
``repeat`` runs after a first one; then the refusal of a "billion laughs" YAML file (9 levels
of 9 aliases) with its peak Python memory (``tracemalloc``).
"""

from __future__ import annotations

import statistics
import time
import tracemalloc
from pathlib import Path

from quarc.errors import QuarcError
from quarc.suites import load_tasks
from quarc.tasks.sources import SUITES, parse_text

_DATA = Path(__file__).resolve().parents[1] / "tasks" / "data"


def _files(src: str) -> list[tuple[str, str]]:
    """``(text, suffix)`` of every file the source reads."""
    if src in SUITES and (_DATA / f"{src}.json").is_file():
        return [((_DATA / f"{src}.json").read_text("utf-8"), ".json")]
    p = Path(src)
    if not p.exists():
        raise QuarcError(f"bench readers: {src} is no built-in suite file, task file or folder")
    files = sorted(f for f in p.iterdir() if f.suffix.lower() in (".yaml", ".yml", ".json")) if p.is_dir() else [p]
    return [(f.read_text("utf-8"), f.suffix.lower()) for f in files]


def _times(fn, repeat: int) -> dict:
    fn()  # the first call imports and caches what every later one finds
    ts = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return {"best_ms": round(min(ts) * 1000, 2), "median_ms": round(statistics.median(ts) * 1000, 2)}


def laughs(levels: int = 9, width: int = 9) -> str:
    lines = ["a0: &a0 [" + ", ".join(['"lol"'] * width) + "]"]
    lines += [f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * width) + "]" for i in range(1, levels + 1)]
    return "\n".join(lines) + "\n"


def bench_readers(sources, repeat: int = 5) -> dict:
    out: dict = {"repeat": repeat, "sources": {}}
    for src in sources:
        files = _files(src)
        n = sum(len(parse_text(t, src, suf)[0]) for t, suf in files)
        out["sources"][src] = {
            "tasks": n, "bytes": sum(len(t.encode("utf-8")) for t, _ in files),
            "parse": _times(lambda: [parse_text(t, src, suf) for t, suf in files], repeat),
            "load_tasks": _times(lambda: load_tasks(src), repeat),
        }
    bomb = laughs()

    def refuse():
        try:
            parse_text(bomb, "laughs", ".yaml")
        except QuarcError:
            return
        raise AssertionError("the billion laughs file was read")

    refuse()
    tracemalloc.start()
    t0 = time.perf_counter()
    refuse()
    took = time.perf_counter() - t0
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    out["billion_laughs"] = {"levels": 9, "refused_ms": round(took * 1000, 3), "peak_kb": round(peak / 1024, 1)}
    return out
