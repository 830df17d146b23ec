"""``quarc bench files``: what one writer per folder and whole-or-nothing files cost a run.

Times, in a temporary folder on the file system of ``--dir``: taking and releasing a run
folder's lock; writing a file of a trace's and of a prompt's size atomically
(:func:`quarc.files.write_atomic`) against a plain ``write_text``; a content-addressed file
verified and kept; a result row appended (:func:`quarc.files.append_whole`, fsynced as the
runner does). Medians of ``--repeats`` in microseconds.
"""

from __future__ import annotations

import os
import statistics
import tempfile
import time
from pathlib import Path

from quarc.eval.lock import run_lock
from quarc.files import append_whole, write_atomic, write_content_addressed


def _median_us(fn, repeats: int) -> float:
    fn()  # warm: the first call makes folders
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return round(statistics.median(times) * 1e6, 1)


def bench_files(repeats: int = 200, directory: str | None = None) -> dict:
    with tempfile.TemporaryDirectory(prefix="quarc-bench-files-", dir=directory) as tmp:
        d = Path(tmp)
        trace = "x" * 20_000  # a symbolic episode's trace is 10-30 kB
        prompt = "p" * 5_215  # the cut prompt
        row = '{"task": "general_easy/1"}'.ljust(700) + "\n"  # a result row is ~0.7 kB

        def lock():
            with run_lock(d / "run", "bench"):
                pass

        fd = os.open(d / "rows.jsonl", os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)

        def append():
            append_whole(fd, row)
            os.fsync(fd)

        def plain_append():
            os.write(fd, row.encode())
            os.fsync(fd)

        try:
            res = {
                "lock_acquire_release_us": _median_us(lock, repeats),
                "trace_20kB_atomic_us": _median_us(lambda: write_atomic(d / "t.json", trace), repeats),
                "trace_20kB_plain_us": _median_us(lambda: (d / "p.json").write_text(trace), repeats),
                "prompt_5kB_content_addressed_kept_us": _median_us(
                    lambda: write_content_addressed(d / "prompt.txt", prompt), repeats),
                "prompt_5kB_exists_check_us": _median_us(lambda: (d / "prompt.txt").exists(), repeats),
                "row_append_whole_fsync_us": _median_us(append, repeats),
                "row_plain_write_fsync_us": _median_us(plain_append, repeats),
            }
        finally:
            os.close(fd)
    res["repeats"] = repeats
    return res
