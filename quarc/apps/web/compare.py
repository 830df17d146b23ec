"""Comparing two sets of episodes (two runs, or two planners of one run), task by task.

Plans are aligned step by step: step k of one with step k of the other, as both start from the
task's initial state. The first divergence is the first step where they differ (one plan may
also simply end there).
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class AlignedStep:
    index: int  # 1-based step number
    a: str | None  # None: that plan has ended
    b: str | None

    @property
    def same(self) -> bool:
        return self.a == self.b


def align(a, b) -> list[AlignedStep]:
    """Both plans side by side, as long as the longer one."""
    a, b = list(a), list(b)
    n = max(len(a), len(b))
    return [AlignedStep(i + 1, a[i] if i < len(a) else None, b[i] if i < len(b) else None) for i in range(n)]


def first_divergence(a, b) -> int | None:
    """The 1-based step where the plans first differ (one may end there), or None when they are the same."""
    a, b = list(a), list(b)
    for i, (x, y) in enumerate(zip(a, b)):
        if x != y:
            return i + 1
    return None if len(a) == len(b) else min(len(a), len(b)) + 1


@dataclass
class TaskComparison:
    task: str
    seed: int
    category: str
    a: dict  # the result rows
    b: dict
    divergence: int | None = None

    @property
    def steps(self) -> list[AlignedStep]:
        """Both plans aligned step by step (made when shown: a page shows a few of many pairs)."""
        return align(self.a.get("plan") or [], self.b.get("plan") or [])

    @property
    def outcome(self) -> str:
        """``both``, ``only A``, ``only B``, ``neither`` succeeded, or ``error``: an episode that
        ended in an error on either side is no failure and no comparison of the planners."""
        if self.a.get("error") or self.b.get("error"):
            return "error"
        sa, sb = bool(self.a.get("success")), bool(self.b.get("success"))
        return "both" if sa and sb else "only A" if sa else "only B" if sb else "neither"


def compare_rows(rows_a, rows_b) -> tuple[list[TaskComparison], list[dict], list[dict]]:
    """Episodes matched on (task, seed); returns the pairs and the rows found on one side only."""
    def key(r):
        return (r["task"], r["seed"])

    by_b = {key(r): r for r in rows_b}
    pairs, only_a = [], []
    for ra in rows_a:
        rb = by_b.pop(key(ra), None)
        if rb is None:
            only_a.append(ra)
            continue
        pa, pb = list(ra.get("plan") or []), list(rb.get("plan") or [])
        pairs.append(TaskComparison(ra["task"], ra["seed"], ra.get("category", ""), ra, rb, first_divergence(pa, pb)))
    pairs.sort(key=lambda c: (c.category, c.task, c.seed))
    return pairs, only_a, list(by_b.values())


def tally(pairs) -> dict:
    out = {"both": 0, "only A": 0, "only B": 0, "neither": 0, "error": 0, "same plan": 0}
    for c in pairs:
        out[c.outcome] += 1
        out["same plan"] += c.divergence is None
    return out
