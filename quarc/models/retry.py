"""Retries with exponential backoff and jitter, honouring ``Retry-After``; the clock is injectable."""

from __future__ import annotations

import email.utils
import random
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass


@dataclass(frozen=True)
class RetryPolicy:
    """``max_retries`` retries after the first attempt; the k-th waits about ``base_delay * 2**k``.

    The wait is drawn in ``[(1 - jitter) * d, d]`` with ``d = min(max_delay, base_delay * 2**k)``
    so that clients that failed together do not retry together. A server's ``Retry-After`` is a
    lower bound (capped at ``max_retry_after``).
    """

    max_retries: int = 4
    base_delay: float = 0.5
    max_delay: float = 30.0
    jitter: float = 0.5
    max_retry_after: float = 120.0

    def delay(self, retry: int, retry_after: float | None = None, rng: Callable[[], float] = random.random) -> float:
        d = min(self.max_delay, self.base_delay * (2 ** retry))
        d *= (1.0 - self.jitter) + self.jitter * rng()
        if retry_after is not None and retry_after > 0:
            d = max(d, min(retry_after, self.max_retry_after))
        return d


def parse_retry_after(headers: Mapping[str, str] | None, now: Callable[[], float] = time.time) -> float | None:
    """Seconds to wait from ``retry-after-ms`` or ``retry-after`` (seconds or an HTTP date)."""
    if not headers:
        return None
    get = headers.get
    ms = get("retry-after-ms") or get("Retry-After-Ms")
    if ms:
        try:
            return max(0.0, float(ms) / 1000.0)
        except ValueError:
            pass
    ra = get("retry-after") or get("Retry-After")
    if not ra:
        return None
    try:
        return max(0.0, float(ra))
    except ValueError:
        pass
    try:
        when = email.utils.parsedate_to_datetime(ra)
    except (TypeError, ValueError):
        return None
    if when is None:
        return None
    return max(0.0, when.timestamp() - now())


class Retryable(Exception):
    """Raised by an attempt that may succeed if tried again."""

    def __init__(self, message: str, retry_after: float | None = None, kind: str = "error"):
        super().__init__(message)
        self.retry_after = retry_after
        self.kind = kind


async def retry_call_async(attempt, policy: RetryPolicy, *, sleep, rng: Callable[[], float] = random.random,
                           on_retry: Callable[[int, Retryable, float], None] | None = None,
                           on_retryable: Callable[[Retryable, float], None] | None = None):
    """Await ``attempt()`` (a coroutine function) until it returns; retry on :class:`Retryable`
    per ``policy``. Returns ``(result, retries)``; after the last retry the last
    :class:`Retryable` is raised with ``.retries`` set; any other exception propagates at once.
    ``sleep(seconds)`` may return an awaitable. ``on_retryable(error, wait)`` is told of every
    retryable failure before its wait (the shared rate limiter pauses everybody on a
    ``Retry-After``)."""
    retries = 0
    while True:
        try:
            return await attempt(), retries
        except Retryable as e:
            if retries >= policy.max_retries:
                e.retries = retries  # type: ignore[attr-defined]
                raise
            wait = policy.delay(retries, e.retry_after, rng)
            if on_retryable is not None:
                on_retryable(e, wait)
            if on_retry is not None:
                on_retry(retries + 1, e, wait)
            r = sleep(wait)
            if r is not None and hasattr(r, "__await__"):
                await r
            retries += 1
