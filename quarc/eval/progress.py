"""Progress on the terminal: episodes done and left, running success rate, calls, tokens, cost, ETA."""

from __future__ import annotations

import sys
import time

from quarc.eval.rows import outcome


class Progress:
    def __init__(self, total: int, done_rows=(), enabled: bool = True, log=print, stream=None):
        self.total = total
        self.done = len(done_rows)
        self.resumed = self.done
        self.ok = sum(outcome(r) == "success" for r in done_rows)
        self.errors = sum(outcome(r) == "error" for r in done_rows)
        self.calls = sum(r.get("model_calls", 0) for r in done_rows)
        self.tokens = sum(r.get("tokens", 0) for r in done_rows)
        self.cost = sum(r.get("cost_usd") or 0.0 for r in done_rows)
        self.enabled = enabled
        self.log = log
        self.stream = stream or sys.stderr
        self.t0 = time.perf_counter()
        self.tty = self.stream.isatty()
        if enabled and self.resumed:
            self.log(f"resuming: {self.resumed} of {total} episodes already done")

    def line(self) -> str:
        new = self.done - self.resumed
        elapsed = time.perf_counter() - self.t0
        left = self.total - self.done
        eta = elapsed / new * left if new else float("nan")
        scored = self.done - self.errors  # an error is no failure: it is not scored (as in table.md)
        rate = f" ({100.0 * self.ok / scored:.1f}%)" if scored else ""
        errors = f" ({self.errors} error{'s' if self.errors != 1 else ''})" if self.errors else ""
        eta_s = "--" if eta != eta else _fmt(eta)
        return (f"[{self.done}/{self.total}] {left} left | success {self.ok}/{scored}{rate}{errors} | "
                f"calls {self.calls} | tokens {self.tokens} | ${self.cost:.4f} | elapsed {_fmt(elapsed)} | ETA {eta_s}")

    def update(self, row: dict) -> None:
        self.done += 1
        kind = outcome(row)
        self.ok += kind == "success"
        self.errors += kind == "error"
        self.calls += row.get("model_calls", 0)
        self.tokens += row.get("tokens", 0)
        self.cost += row.get("cost_usd") or 0.0
        if not self.enabled:
            return
        mark = {"success": "ok  ", "failure": "FAIL", "error": "ERR "}[kind]
        head = f"{mark} {row['planner']:10s} {row['task']:26s}"
        if self.tty:
            self.stream.write("\r\x1b[2K" + head + "  " + self.line())
            self.stream.flush()
        else:
            self.stream.write(head + "  " + self.line() + "\n")
            self.stream.flush()

    def close(self) -> None:
        if self.enabled and self.tty:
            self.stream.write("\n")
            self.stream.flush()


def _fmt(seconds: float) -> str:
    s = int(round(seconds))
    return f"{s // 3600}h{s // 60 % 60:02d}m" if s >= 3600 else f"{s // 60}m{s % 60:02d}s"
