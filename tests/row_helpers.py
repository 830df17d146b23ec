"""What tests that compare rows, steps and traces of two runs share: the fields that time them."""

from __future__ import annotations

#: The fields that hold times (they differ between any two runs of the same episodes).
TIMING = {"wall_s", "latency_s", "exec_s", "render_s"}


def untimed(obj):
    """``obj`` (rows, a trace, nested dicts and lists) without its :data:`TIMING` fields."""
    if isinstance(obj, dict):
        return {k: untimed(v) for k, v in obj.items() if k not in TIMING}
    if isinstance(obj, list):
        return [untimed(v) for v in obj]
    return obj
