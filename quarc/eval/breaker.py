"""Fail fast on a dead backend: stop scheduling episodes after N in a row could not reach it.

Each episode already retries its requests (with backoff); when the server is down, every further
episode would spend the same retries to fail the same way. The breaker watches the rows as they
finish: after ``limit`` consecutive episodes that ended with ``error_kind == "unavailable"`` it
opens, the runner schedules no new episode (those in flight finish), and the run ends with one
message. The episodes not run are not recorded, so ``--resume`` runs them once the server is
back (``--retry-errors`` also reruns the failed ones).
"""

from __future__ import annotations


class CircuitBreaker:
    def __init__(self, limit: int = 3):
        self.limit = limit
        self.streak = 0
        self.last_error: str | None = None
        self.open = False

    def record(self, row: dict) -> None:
        if row.get("error_kind") == "unavailable":
            self.streak += 1
            self.last_error = row.get("error")
            if self.limit and self.streak >= self.limit:
                self.open = True
        else:
            self.streak = 0

    def tripped(self) -> bool:
        return self.open

    def message(self, not_run: int) -> str:
        return (f"stopped after {self.streak} episodes in a row could not reach the model ({self.last_error}); "
                f"{not_run} episode(s) not run: fix the server, then --resume --retry-errors")
