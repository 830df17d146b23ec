"""A backend that serves recorded answers: for tests, and to share a run without its model.

The source is a model cache database (``.sqlite``/``.db``, written with ``--cache write`` or
``readwrite``) or a JSONL file with one record per line, as ``quarc models export`` writes::

    {"request_key": "...", "identity": {"model": "gpt-4o", ...}, "request": {...}, "completion": {"text": "...", ...}}

A request is matched on its messages (image bytes by hash) and generation parameters, the same
canonical form the cache uses; ``model=NAME`` restricts the match to answers recorded from that
model when a file holds several. A request that was not recorded raises
:class:`ModelResponseError` saying so: a replay never invents an answer.
"""

from __future__ import annotations

import json
import threading
import time
from pathlib import Path

from quarc.errors import QuarcError
from quarc.models.base import Capabilities, Completion, GenerationParams, Message, ModelResponseError
from quarc.models.cache import CacheStore, completion_from_dict, is_sampled, request_record
from quarc.models.options import check_backend_options


def _load(path: Path) -> list[dict]:
    if not path.is_file():
        raise QuarcError(f"no recorded answers at {path} (a model cache .sqlite or a .jsonl export)")
    with path.open("rb") as f:
        head = f.read(16)
    if head.startswith(b"SQLite format 3"):
        return list(CacheStore(path, readonly=True).records())
    out = []
    # JSON Lines: only "\n" ends a line (the export writes text as it is: an answer may hold U+2028);
    # a byte order mark may open the file
    for n, line in enumerate(path.read_text("utf-8").removeprefix("\ufeff").split("\n"), 1):
        if not line.strip():
            continue
        try:
            rec = json.loads(line)
            if not isinstance(rec, dict) or "request_key" not in rec or "text" not in rec["completion"]:
                raise ValueError("needs 'request_key' and 'completion' with 'text'")
        except (ValueError, TypeError, KeyError) as e:
            raise QuarcError(f"{path}:{n}: not a recorded answer: {e}") from None
        out.append(rec)
    return out


class ReplayModel:
    """Answers from a recording; ``calls`` counts requests, ``missing`` those not recorded."""

    def __init__(self, source: str | Path, model: str | None = None, vision: bool = True,
                 name: str | None = None):
        self.path = Path(source)
        self.only_model = model
        records = _load(self.path)
        self._by_request: dict[str, list[dict]] = {}
        for rec in records:
            if model is not None and rec.get("identity", {}).get("model") != model:
                continue
            self._by_request.setdefault(rec["request_key"], []).append(rec)
        self.recorded = sum(len(v) for v in self._by_request.values())
        self.name = name or f"replay:{self.path.name}"
        self.capabilities = Capabilities(vision=vision, max_context=1_000_000, structured_output=True)
        self.calls = self.missing = 0
        self._occurrences: dict[str, int] = {}
        self._lock = threading.Lock()

    def __repr__(self) -> str:
        return f"ReplayModel({str(self.path)!r}, recorded={self.recorded})"

    def cache_identity(self) -> dict:
        return {"backend": "replay", "model": self.only_model or self.name}

    def config(self) -> dict:
        return {"backend": "replay", "model": self.name, "source": str(self.path), "recorded": self.recorded}

    def complete(self, messages: list[Message], params: GenerationParams = GenerationParams()) -> Completion:
        t0 = time.perf_counter()
        with self._lock:
            self.calls += 1
        rec = request_record({}, messages, params)
        occurrence = 0
        if is_sampled(params):
            with self._lock:
                occurrence = self._occurrences.get(rec["request_key"], 0)
                self._occurrences[rec["request_key"]] = occurrence + 1
            rec = request_record({}, messages, params, occurrence)
        found = self._by_request.get(rec["request_key"], [])
        models = sorted({str(r.get("identity", {}).get("model")) for r in found})
        if not found:
            with self._lock:
                self.missing += 1
            user = next((m.text for m in reversed(messages) if m.role == "user"), "")
            raise ModelResponseError(
                f"replay {self.path.name}: this request was not recorded (request key {rec['request_key'][:12]}, "
                f"{len(messages)} messages, last user text starts {user[:60]!r}; {self.recorded} answers recorded)")
        if len(models) > 1:
            raise ModelResponseError(f"replay {self.path.name}: this request was recorded from several models "
                                     f"({', '.join(models)}); choose one with model=NAME")
        c = completion_from_dict(found[-1]["completion"], cached=True, latency_s=time.perf_counter() - t0)
        c.meta["replay"] = str(self.path.name)
        return c


def make(arg: str | None = None, **options) -> ReplayModel:
    """The ``replay`` backend: ``replay:<path to a cache .sqlite or a .jsonl export>``."""
    options = check_backend_options("replay", options)
    if not arg:
        raise QuarcError("the replay backend needs a file: replay:<path to .sqlite or .jsonl>")
    return ReplayModel(arg, **options)
