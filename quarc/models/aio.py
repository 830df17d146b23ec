"""One asyncio event loop per process, on a daemon thread, for the asynchronous model clients.

Planners call ``model.complete()`` synchronously, from the thread that runs their episode. A
backend with an asynchronous client hands the network part of the call to this loop
(:func:`run`) and the episode's thread waits for it without holding the GIL, so that the
physics and rendering of other episodes run meanwhile. All in-flight requests of the process
share the loop, and with it one connection pool and one rate limiter
(:mod:`quarc.models.ratelimit`).
"""

from __future__ import annotations

import asyncio
import os
import threading
from collections.abc import Coroutine

from quarc.gate import waiting

_LOCK = threading.Lock()
_STATE: dict = {}


def loop() -> asyncio.AbstractEventLoop:
    """The process's loop, started on first use (again in a forked child: a loop's thread does
    not survive a fork)."""
    with _LOCK:
        if _STATE.get("pid") != os.getpid() or not _STATE["thread"].is_alive():
            lp = asyncio.new_event_loop()
            t = threading.Thread(target=lp.run_forever, name="quarc-model-io", daemon=True)
            t.start()
            _STATE.update(pid=os.getpid(), loop=lp, thread=t)
        return _STATE["loop"]


def run(coro: Coroutine):
    """Run ``coro`` on the process's loop and return its result (or raise its exception) in the
    calling thread. Not for the loop's own thread."""
    lp = loop()
    if threading.current_thread() is _STATE["thread"]:
        coro.close()
        raise RuntimeError("quarc.models.aio.run called from the model loop's own thread")
    fut = asyncio.run_coroutine_threadsafe(coro, lp)
    try:
        with waiting():  # the thread's core, if it has one of a gate, is another's meanwhile
            return fut.result()
    except BaseException:  # Ctrl-C while waiting: the request is cancelled, not left running
        fut.cancel()
        raise
