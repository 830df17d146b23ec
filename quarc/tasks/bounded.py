"""Bounded parsing of untrusted files: task files (YAML, JSON), suites and plan files.

Work and memory are bounded before anything is built from a file, and a file over a bound is
refused with one line naming the bound (never with the input it expands to):

- a file larger than :data:`MAX_FILE_BYTES` is refused before it is read;
- YAML is measured first from its parse events (one pass, linear in the text): the document it
  expands to (aliases counted as often as they are used) may hold at most
  :data:`MAX_YAML_NODES` values and nest :data:`MAX_DEPTH` levels; a recursive alias is
  refused. A "billion laughs" file of a few lines expands to 10**9 nodes and is refused in
  microseconds, where building it took minutes and gigabytes. Anchors and aliases within the
  bounds are read as YAML defines them;
- JSON may nest :data:`MAX_DEPTH` levels;
- an integer may have :data:`MAX_INT_DIGITS` digits (no count of balls or coordinate needs more;
  Python refuses to convert beyond 4300 digits with a message about its own settings).

The text formats themselves are read as their specifications say: a UTF-8 byte order mark at the
start of a file is allowed (RFC 8259 lets a parser ignore it, YAML 1.2 allows it), and in JSON
Lines only ``\\n`` ends a line (``\\r\\n`` too, the ``\\r`` being JSON whitespace): U+2028, U+0085
and the like inside a string are text (:func:`jsonl_lines`).
"""

from __future__ import annotations

import json
from pathlib import Path

import yaml

from quarc.errors import QuarcError

MAX_FILE_BYTES = 16 * 1024 * 1024  # 16 MiB: the built-in suites are 0.14 and 0.24 MB for 150 tasks each
MAX_YAML_NODES = 200_000  # nodes after alias expansion; a v1 task is about 100
MAX_DEPTH = 64  # levels of nesting; a task is about 6 deep
MAX_INT_DIGITS = 100

BOM = "\ufeff"


class TooLarge(QuarcError):
    """A file over one of the bounds; the message names the bound, not the content."""


def file_size_problem(path: Path, limit: int = MAX_FILE_BYTES) -> str | None:
    try:
        size = path.stat().st_size
    except OSError:
        return None  # reading it says why
    if size > limit:
        return f"{path} is {size:,} bytes, more than the {limit:,} a task or plan file may have"
    return None


def read_text(path: Path, limit: int = MAX_FILE_BYTES) -> str:
    """The UTF-8 text of ``path`` (a leading byte order mark dropped); :class:`TooLarge` when the
    file is over ``limit`` bytes (checked before reading and while reading: a file that grows or a
    device with no size is read at most ``limit + 1`` bytes)."""
    why = file_size_problem(path, limit)
    if why:
        raise TooLarge(why)
    chunks, total = [], 0
    with open(path, "rb") as f:
        while chunk := f.read(1 << 20):  # not read(limit + 1): that allocates the limit at once
            total += len(chunk)
            if total > limit:
                raise TooLarge(f"{path} is more than the {limit:,} bytes a task or plan file may have")
            chunks.append(chunk)
    return b"".join(chunks).decode("utf-8").removeprefix(BOM)


def jsonl_lines(text: str):
    """``(line number, line)`` of a JSON Lines text: lines end at ``\\n`` only (a ``\\r`` before it
    is JSON whitespace); a blank line, and the empty text after a last ``\\n``, are skipped."""
    for n, line in enumerate(text.split("\n"), 1):
        if line.strip(" \t\r"):
            yield n, line


# --- numbers ---------------------------------------------------------------------------------------------
def _int(text: str) -> int:
    digits = len(text.lstrip("+-"))
    if digits > MAX_INT_DIGITS:
        raise ValueError(f"a number of {digits:,} digits (at most {MAX_INT_DIGITS})")
    return int(text)


# --- JSON ------------------------------------------------------------------------------------------------
def depth_problem(obj) -> str | None:
    """Why the parsed JSON value ``obj`` nests too deeply, or None (iterative: no recursion)."""
    level = [obj] if isinstance(obj, (dict, list)) else []
    for _ in range(MAX_DEPTH):  # level by level: only the containers are walked
        if not level:
            return None
        nxt = []
        for o in level:
            for v in (o.values() if type(o) is dict else o):
                if type(v) is dict or type(v) is list:
                    nxt.append(v)
        level = nxt
    return f"nested more than {MAX_DEPTH} levels deep" if level else None


def load_json(text: str, **kw):
    """``json.loads`` with the bounds: ``ValueError`` (one line) for a number of too many digits
    or a document nested too deeply; ``json.JSONDecodeError`` as ``json.loads`` raises it."""
    try:
        obj = json.loads(text, parse_int=_int, **kw)
    except RecursionError:
        raise ValueError(f"nested more than {MAX_DEPTH} levels deep") from None
    why = depth_problem(obj)
    if why:
        raise ValueError(why)
    return obj


def _unique_pairs(pairs):
    out = {}
    for k, v in pairs:
        if k in out:
            raise ValueError(f"the key {k!r} is given twice in one object")
        out[k] = v
    return out


def _no_constant(name: str):
    raise ValueError(f"{name} is not a number")


def load_strict_json(text: str):
    """:func:`load_json` that also refuses a key given twice in one object and ``NaN``/``Infinity``
    (``ValueError``, one line): what every reader of a user's JSON (task files, plan files) takes."""
    return load_json(text, object_pairs_hook=_unique_pairs, parse_constant=_no_constant)


# --- YAML ------------------------------------------------------------------------------------------------
_OPEN = (yaml.SequenceStartEvent, yaml.MappingStartEvent)
_CLOSE = (yaml.SequenceEndEvent, yaml.MappingEndEvent)


def _measure(text: str, loader_cls) -> str | None:
    """Why the YAML ``text`` nests too deeply or expands to too much, or None: one pass over its
    parse events, before anything is composed or built.

    A collection's expanded size (its values, aliases counted each time they are used) is summed
    as it closes and kept under its anchor, so that an alias adds its anchor's size in one step:
    the pass is linear in the text, whatever it expands to. libyaml's parser is a state machine;
    its composer recurses in C (a few thousand ``[`` overflowed the stack), so the depth is
    checked here, first.
    """
    loader = loader_cls(text)
    sizes: dict[str, int] = {}  # anchor -> expanded size of its node
    stack: list[list] = []  # open collections: [size so far, anchor]
    top = 0
    try:
        while (ev := loader.get_event()) is not None:
            kind = type(ev)
            if kind is yaml.ScalarEvent:
                size = 1
                if ev.anchor is not None:
                    sizes[ev.anchor] = 1
            elif kind in _OPEN:
                stack.append([1, ev.anchor])
                if ev.anchor is not None:
                    sizes.pop(ev.anchor, None)  # open: an alias to it now is recursive
                if len(stack) > MAX_DEPTH:
                    return f"it is nested more than {MAX_DEPTH} levels deep"
                continue
            elif kind in _CLOSE:
                size, anchor = stack.pop()
                if anchor is not None:
                    sizes[anchor] = size
            elif kind is yaml.AliasEvent:
                size = sizes.get(ev.anchor)
                if size is None:
                    if any(a == ev.anchor for _, a in stack):
                        return "an alias refers to a node that contains it (a recursive document)"
                    size = 1  # an unknown anchor: the composer says so
            else:
                continue
            if stack:
                stack[-1][0] += size
                size = stack[-1][0]
            else:
                top += size
                size = top
            if size > MAX_YAML_NODES:
                return (f"it expands to more than {MAX_YAML_NODES:,} values (aliases counted each time they are "
                        "used: a 'billion laughs' document?)")
    finally:
        loader.dispose()
    return None


def load_yaml(text: str, loader_cls):
    """The single YAML document of ``text`` built with ``loader_cls`` (a SafeLoader subclass),
    after its nesting and expansion were measured; ``yaml.YAMLError`` for a document over the
    bounds (or not YAML)."""
    why = _measure(text, loader_cls)
    if why:
        raise yaml.YAMLError(why)
    return yaml.load(text, Loader=loader_cls)  # noqa: S506 - a SafeLoader subclass


def _construct_int(loader, node):
    value = str(node.value)
    digits = len(value.replace("_", "").lstrip("+-"))
    if digits > MAX_INT_DIGITS:
        raise yaml.constructor.ConstructorError(None, None, f"a number of {digits:,} digits (at most "
                                                f"{MAX_INT_DIGITS})", node.start_mark)
    return yaml.constructor.SafeConstructor.construct_yaml_int(loader, node)


def bounded_loader(cls):
    """Register the bounded integer constructor on the loader class ``cls`` (returns it)."""
    cls.add_constructor("tag:yaml.org,2002:int", _construct_int)
    return cls
