"""A rate limiter shared by every request of a process: requests and tokens per minute, and the
server's ``429`` pauses.

- ``rpm``: at most this many requests start in any 60 s window; ``tpm``: at most this many
  tokens (estimated before the request, corrected by the usage the server reports) in any 60 s
  window. A request larger than the whole token budget waits for an empty window and goes alone.
- :meth:`RateLimiter.pause`: a ``429`` with ``Retry-After: S`` stops every request of the
  process for S seconds, not only the one that got it (the server's limit is the account's,
  not the episode's).

It lives on the model loop (:mod:`quarc.models.aio`): its methods are called from that one
thread, so it needs no lock. The clock and sleep are injectable for tests.

``pause_file``: the processes of one run (``--workers N``) share their pauses through this file
(the wall-clock time until which everybody waits); their rpm/tpm budgets are split between them
instead (:meth:`quarc.eval.worker.Worker.model`).
"""

from __future__ import annotations

import asyncio
import os
import time
from collections import deque

WINDOW_S = 60.0


class RateLimiter:
    def __init__(self, rpm: int | None = None, tpm: int | None = None, clock=time.monotonic, sleep=None,
                 pause_file: str | None = None, wall=time.time):
        self.rpm, self.tpm = rpm, tpm
        self.pause_file, self._wall = pause_file, wall
        self._clock = clock
        self._sleep = sleep or asyncio.sleep
        self._window: deque[list] = deque()  # [start time, tokens] of the requests of the last minute
        self.paused_until = 0.0
        self.waited_s = 0.0  # total time requests waited here (reported by benchmarks)

    def pause(self, seconds: float) -> None:
        """Every request waits until ``seconds`` from now (a server's ``Retry-After``)."""
        self.paused_until = max(self.paused_until, self._clock() + max(0.0, seconds))
        if self.pause_file:
            until = self._wall() + max(0.0, seconds)
            if until > self._shared_pause():
                tmp = f"{self.pause_file}.{os.getpid()}.tmp"
                try:
                    with open(tmp, "w", encoding="ascii") as f:
                        f.write(repr(until))
                    os.replace(tmp, self.pause_file)
                except OSError:  # the pause still holds in this process
                    pass

    def _shared_pause(self) -> float:
        """Until when (wall clock) the run's other processes asked everybody to wait."""
        try:
            with open(self.pause_file, encoding="ascii") as f:
                return float(f.read().strip() or 0.0)
        except (OSError, ValueError):
            return 0.0

    def _delay(self, tokens: int) -> float:
        now = self._clock()
        while self._window and self._window[0][0] <= now - WINDOW_S:
            self._window.popleft()
        if self.paused_until > now:
            return self.paused_until - now
        if self.pause_file:
            left = self._shared_pause() - self._wall()
            if left > 0:
                return left
        if self._window:
            oldest = self._window[0][0] + WINDOW_S - now
            if self.rpm is not None and len(self._window) >= self.rpm:
                return oldest
            if self.tpm is not None and sum(e[1] for e in self._window) + tokens > self.tpm:
                return oldest
        return 0.0

    async def acquire(self, tokens: int = 0) -> list:
        """Wait until a request of about ``tokens`` tokens may start; returns its entry, for
        :meth:`settle`."""
        while True:
            d = self._delay(tokens)
            if d <= 0:
                break
            self.waited_s += d
            r = self._sleep(d)
            if asyncio.iscoroutine(r):
                await r
        entry = [self._clock(), int(tokens)]
        self._window.append(entry)
        return entry

    @staticmethod
    def settle(entry: list, tokens: int) -> None:
        """The request's real token count, once the server has said it."""
        entry[1] = int(tokens)
