"""argparse types for the numbers and paths of the command line: a bad value is one line from
argparse (``argument --workers: must be a whole number >= 1, got '-1'``), never a traceback and
never a value that is silently read as something else."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from quarc.tasks.variants import MAX_VARIANTS

#: Bounds of an image side in pixels (observation images, renders).
MIN_SIDE, MAX_SIDE = 16, 7680


def _int(text: str, lo: int, what: str) -> int:
    try:
        v = int(text, 10)
    except (TypeError, ValueError):
        raise argparse.ArgumentTypeError(f"must be {what}, got {text!r}") from None
    if v < lo:
        raise argparse.ArgumentTypeError(f"must be {what}, got {text!r}")
    return v


def positive_int(text: str) -> int:
    return _int(text, 1, "a whole number >= 1")


def worlds_setting(text: str) -> str:
    """``auto`` or a whole number >= 0: the pool of worlds per worker process (``$QUARC_WORLDS``)."""
    return _auto_or_count(text, "a world per episode")


def slots_setting(text: str) -> str:
    """``auto`` or a whole number >= 0: the episodes of a worker process computing at once (``$QUARC_SLOTS``)."""
    return _auto_or_count(text, "no limit")


def _auto_or_count(text: str, zero: str) -> str:
    """``auto``, or a whole number >= 0 as text (``zero``: what 0 means)."""
    if str(text).strip() == "auto":
        return "auto"
    return str(_int(text, 0, f"auto or a whole number >= 0 (0: {zero})"))


def positive_int_list(text: str) -> list[int]:
    """``32,64,128``: distinct whole numbers >= 1, in the order given."""
    parts = [t.strip() for t in str(text).split(",")]
    what = "a whole number >= 1 or a list of distinct ones (e.g. 32,64,128)"
    out = [_int(t, 1, what) if t else _int(text, 1, what) for t in parts]
    dup = sorted({v for v in out if out.count(v) > 1})
    if dup:
        raise argparse.ArgumentTypeError(f"must be {what}, got {text!r} ({', '.join(map(str, dup))} twice)")
    return out


def non_negative_int(text: str) -> int:
    return _int(text, 0, "a whole number >= 0")


def _float(text: str, lo: float, hi: float, what: str, lo_open: bool = False) -> float:
    try:
        v = float(text)
    except (TypeError, ValueError):
        raise argparse.ArgumentTypeError(f"must be {what}, got {text!r}") from None
    if not math.isfinite(v) or v < lo or v > hi or (lo_open and v == lo):
        raise argparse.ArgumentTypeError(f"must be {what}, got {text!r}")
    return v


def positive_float(text: str) -> float:
    return _float(text, 0.0, math.inf, "a number > 0", lo_open=True)


def temperature(text: str) -> float:
    """A sampling temperature: 0 (greedy) to 2, the range OpenAI-compatible servers take."""
    return _float(text, 0.0, 2.0, "a temperature from 0 to 2")


def variant_count(text: str) -> int:
    """The number of phrasings or layouts per task: 2..10 (the task's own is the first)."""
    v = _int(text, 2, f"a number of variants from 2 to {MAX_VARIANTS} (the task's own is the first)")
    if v > MAX_VARIANTS:
        raise argparse.ArgumentTypeError(f"must be a number of variants from 2 to {MAX_VARIANTS}, got {text!r}")
    return v


def image_size(text: str) -> tuple[int, int] | None:
    """``WxH`` in pixels (each side 16..7680), or ``none``/``off`` for no images."""
    low = text.strip().lower()
    if low in ("none", "off"):
        return None
    w, sep, h = low.partition("x")
    try:
        size = (int(w, 10), int(h, 10))
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be WIDTHxHEIGHT in pixels (e.g. 960x540) or none, got {text!r}") from None
    if not sep or not all(MIN_SIDE <= v <= MAX_SIDE for v in size):
        raise argparse.ArgumentTypeError(f"must be WIDTHxHEIGHT with each side {MIN_SIDE}..{MAX_SIDE} pixels, "
                                         f"got {text!r}")
    return size


def frame_size(text: str) -> tuple[int, int]:
    """``WxH`` of a rendered frame: an :func:`image_size`, at most 1920x1080 (the renderer's
    offscreen buffer)."""
    try:
        size = image_size(text)
    except argparse.ArgumentTypeError:
        size = None
    if size is None or size[0] > 1920 or size[1] > 1080:
        raise argparse.ArgumentTypeError(f"must be WIDTHxHEIGHT from {MIN_SIDE}x{MIN_SIDE} to 1920x1080, got {text!r}")
    return size


def side(text: str) -> int:
    v = _int(text, MIN_SIDE, f"a number of pixels from {MIN_SIDE} to {MAX_SIDE}")
    if v > MAX_SIDE:
        raise argparse.ArgumentTypeError(f"must be a number of pixels from {MIN_SIDE} to {MAX_SIDE}, got {text!r}")
    return v


def output_file(text: str) -> str:
    """A file to write (or ``-`` for stdout): not a folder, and in a folder that can exist."""
    if text == "-":
        return text
    p = Path(text)
    if p.is_dir():
        raise argparse.ArgumentTypeError(f"{text!r} is a folder; name a file to write")
    for parent in p.parents:
        if parent.exists():
            if not parent.is_dir():
                raise argparse.ArgumentTypeError(f"{text!r} cannot be written: {str(parent)!r} is a file, not a folder")
            break
    return text


def output_dir(text: str) -> str:
    """A folder to write into: not an existing file, and under folders (not files)."""
    p = Path(text)
    if p.exists() and not p.is_dir():
        raise argparse.ArgumentTypeError(f"{text!r} is a file; name a folder for the run")
    for parent in p.parents:
        if parent.exists():
            if not parent.is_dir():
                raise argparse.ArgumentTypeError(f"{text!r} cannot be created: {str(parent)!r} is a file, not a folder")
            break
    return text


def add_robustness_arguments(p: argparse.ArgumentParser) -> None:
    """``--faults`` and ``--perturb`` (``quarc eval``, ``quarc play``); parsed and checked by
    :func:`quarc.world.faults.parse_faults` and :func:`quarc.world.perception.parse_perturbations`."""
    p.add_argument("--faults", nargs="+", default=[], metavar="NAME[=P]",
                   help="inject execution faults, each striking with probability P (see quarc faults; default: none)")
    p.add_argument("--perturb", nargs="+", default=[], metavar="NAME[=P]",
                   help="perturb the planner's object list, per episode with probability P (see quarc perturbations)")
