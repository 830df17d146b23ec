"""A persistent cache of model answers in SQLite, keyed by the full request.

The key is the SHA-256 of a canonical JSON of

- the backend's identity (``model.cache_identity()``: kind, model name, base URL without
  credentials, and the options that change what is sent); never an API key;
- the messages: role, text and the SHA-256 of every image's bytes, in order;
- the generation parameters: temperature, max tokens, seed, stop strings, constraint;
- for sampled requests (temperature > 0 without a seed), the occurrence: the k-th identical
  request in this wrapper gets its own entry, so that k samples stay k samples and a rerun
  gets the same k answers back.

Modes: ``off`` (no cache), ``read`` (serve hits, call the model on a miss, store nothing),
``write`` (always call the model and store the answer), ``readwrite`` (serve hits, call and
store on a miss). Errors are never cached: a rerun retries what failed and gets back
everything that was answered before the failure.

The database is safe to share between threads and processes: one connection per thread and
process, WAL journal, short transactions, and retries when SQLite says the database is locked.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import sqlite3
import threading
import time
from collections.abc import Iterator
from dataclasses import asdict
from pathlib import Path

from quarc.errors import QuarcError, UnknownNameError
from quarc.models.base import Capabilities, Completion, GenerationParams, Message
from quarc.files import open_atomic
from quarc.models.secrets import is_known_secret

log = logging.getLogger("quarc.models.cache")

MODES = ("off", "read", "write", "readwrite")
KEY_VERSION = "quarc-model-cache-v1"
DEFAULT_PATH = Path(".quarc-cache") / "models.sqlite"
ENV_PATH = "QUARC_CACHE"


def default_cache_path() -> Path:
    """``$QUARC_CACHE`` when set, else ``.quarc-cache/models.sqlite`` under the current directory."""
    return Path(os.environ.get(ENV_PATH) or DEFAULT_PATH)


# --- keys -----------------------------------------------------------------------------------
def _sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def canonical_json(obj) -> str:
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), ensure_ascii=False, allow_nan=False)


def canonical_messages(messages) -> list[dict]:
    return [{"role": m.role, "text": m.text, "images": ["sha256:" + _sha256(bytes(i)) for i in m.images]}
            for m in messages]


def canonical_params(params: GenerationParams) -> dict:
    return {
        "temperature": float(params.temperature),
        "max_tokens": int(params.max_tokens),
        "seed": None if params.seed is None else int(params.seed),
        "stop": list(params.stop),
        "constraint": params.constraint,
    }


def is_sampled(params: GenerationParams) -> bool:
    """Whether two identical requests may get different answers (so each gets its own entry)."""
    return float(params.temperature) > 0 and params.seed is None


def identity_of(model) -> dict:
    """What identifies ``model``'s answers: its ``cache_identity()``, else its class and name."""
    ident = getattr(model, "cache_identity", None)
    if callable(ident):
        d = dict(ident())
    else:
        cls = type(model)
        d = {"backend": f"{cls.__module__}:{cls.__qualname__}", "model": getattr(model, "name", cls.__name__)}
    for k, v in d.items():
        low = k.lower()
        if "key" in low or "secret" in low or "password" in low or (low.endswith("token") and low != "max_tokens"):
            raise QuarcError(f"cache identity of {d.get('model')!r} has a field {k!r} that looks like a credential")
        if is_known_secret(json.dumps(v, default=str)):
            raise QuarcError(f"cache identity of {d.get('model')!r} holds a secret in {k!r}")
    return d


def request_record(identity: dict, messages, params: GenerationParams, occurrence: int = 0) -> dict:
    """The canonical request and its two keys: ``key`` (with the backend) and ``request_key`` (without)."""
    req = {"messages": canonical_messages(messages), "params": canonical_params(params)}
    if occurrence:
        req["occurrence"] = int(occurrence)
    request_key = _sha256(canonical_json({"v": KEY_VERSION, "request": req}).encode("utf-8"))
    key = _sha256(canonical_json({"v": KEY_VERSION, "identity": identity, "request": req}).encode("utf-8"))
    return {"key": key, "request_key": request_key, "identity": identity, "request": req}


def cache_key(model, messages, params: GenerationParams = GenerationParams(), occurrence: int = 0) -> str:
    return request_record(identity_of(model), messages, params, occurrence)["key"]


# --- completions as records -----------------------------------------------------------------
_FIELDS = ("text", "model", "prompt_tokens", "completion_tokens", "latency_s", "cost_usd", "images_dropped",
           "retries", "meta")


def completion_to_dict(c: Completion) -> dict:
    d = asdict(c)
    return {k: d[k] for k in _FIELDS}


def completion_from_dict(d: dict, cached: bool = True, latency_s: float | None = None) -> Completion:
    """A recorded answer served again: ``cached=True``, no cost, the original figures in ``meta``."""
    meta = dict(d.get("meta") or {})
    if cached:
        meta["original"] = {"latency_s": d.get("latency_s", 0.0), "cost_usd": d.get("cost_usd"),
                            "retries": d.get("retries", 0)}
    return Completion(
        text=d["text"], model=d.get("model", ""), prompt_tokens=int(d.get("prompt_tokens", 0)),
        completion_tokens=int(d.get("completion_tokens", 0)),
        latency_s=d.get("latency_s", 0.0) if latency_s is None else latency_s,
        cached=cached, cost_usd=(0.0 if d.get("cost_usd") is not None else None) if cached else d.get("cost_usd"),
        images_dropped=int(d.get("images_dropped", 0)), retries=0 if cached else int(d.get("retries", 0)), meta=meta,
    )


# --- the store ------------------------------------------------------------------------------
_SCHEMA = """
CREATE TABLE IF NOT EXISTS completions (
    key TEXT PRIMARY KEY,
    request_key TEXT NOT NULL,
    model TEXT NOT NULL,
    identity TEXT NOT NULL,
    request TEXT NOT NULL,
    completion TEXT NOT NULL,
    created REAL NOT NULL
);
CREATE INDEX IF NOT EXISTS completions_request_key ON completions(request_key);
"""


class CacheStore:
    """The SQLite file. One connection per (process, thread); every write is one short transaction."""

    def __init__(self, path: str | Path | None = None, timeout_s: float = 30.0, readonly: bool = False):
        self.path = Path(path) if path is not None else default_cache_path()
        self.timeout_s = timeout_s
        self.readonly = readonly
        self._local = threading.local()
        if not readonly:
            self.path.parent.mkdir(parents=True, exist_ok=True)
        elif not self.path.is_file():
            raise QuarcError(f"no model cache at {self.path}")
        self._retry(lambda con: con.executescript(_SCHEMA) if not readonly else None)

    def __repr__(self) -> str:
        return f"CacheStore({str(self.path)!r})"

    def _connect(self) -> sqlite3.Connection:
        key = (os.getpid(), threading.get_ident())
        con = getattr(self._local, "con", None)
        if con is not None and getattr(self._local, "owner", None) == key:
            return con
        if self.readonly:
            con = sqlite3.connect(f"file:{self.path}?mode=ro", uri=True, timeout=self.timeout_s,
                                  isolation_level=None, check_same_thread=False)
        else:
            con = sqlite3.connect(str(self.path), timeout=self.timeout_s, isolation_level=None,
                                  check_same_thread=False)
            con.execute("PRAGMA journal_mode=WAL")
            con.execute("PRAGMA synchronous=NORMAL")
        con.execute(f"PRAGMA busy_timeout={int(self.timeout_s * 1000)}")
        self._local.con, self._local.owner = con, key
        return con

    def _retry(self, fn, attempts: int = 8):
        delay = 0.02
        for i in range(attempts):
            try:
                return fn(self._connect())
            except sqlite3.OperationalError as e:
                if "locked" not in str(e) and "busy" not in str(e) or i == attempts - 1:
                    raise QuarcError(f"model cache {self.path}: {e}") from None
                time.sleep(delay)
                delay = min(delay * 2, 1.0)
            except sqlite3.DatabaseError as e:
                raise QuarcError(f"model cache {self.path} is not a usable SQLite database: {e}") from None

    def get(self, key: str) -> dict | None:
        row = self._retry(lambda con: con.execute("SELECT completion FROM completions WHERE key = ?", (key,)).fetchone())
        return json.loads(row[0]) if row else None

    def put(self, record: dict, completion: Completion | dict) -> None:
        comp = completion if isinstance(completion, dict) else completion_to_dict(completion)
        values = (record["key"], record["request_key"], str(record["identity"].get("model", "")),
                  canonical_json(record["identity"]), canonical_json(record["request"]), json.dumps(comp), time.time())

        def write(con):
            con.execute("INSERT OR REPLACE INTO completions (key, request_key, model, identity, request, completion, "
                        "created) VALUES (?, ?, ?, ?, ?, ?, ?)", values)

        self._retry(write)

    def __len__(self) -> int:
        return self._retry(lambda con: con.execute("SELECT COUNT(*) FROM completions").fetchone()[0])

    def records(self) -> Iterator[dict]:
        """Every entry as ``{key, request_key, identity, request, completion}``, oldest first."""
        rows = self._retry(lambda con: con.execute(
            "SELECT key, request_key, identity, request, completion FROM completions ORDER BY created, key").fetchall())
        for key, rkey, ident, req, comp in rows:
            yield {"key": key, "request_key": rkey, "identity": json.loads(ident), "request": json.loads(req),
                   "completion": json.loads(comp)}

    def export_jsonl(self, out: str | Path) -> int:
        """Write every entry to a JSONL file that the ``replay`` backend reads; returns the count."""
        n = 0
        with open_atomic(Path(out)) as f:  # whole or not at all
            for rec in self.records():
                f.write(json.dumps(rec, ensure_ascii=False) + "\n")
                n += 1
        return n

    def close(self) -> None:
        con = getattr(self._local, "con", None)
        if con is not None:
            con.close()
            self._local.con = None


# --- the wrapper ----------------------------------------------------------------------------
class CachedModel:
    """``model`` behind the cache. Counts ``calls`` (real model calls), ``hits`` and ``misses``."""

    def __init__(self, model, store: CacheStore | str | Path | None = None, mode: str = "readwrite"):
        if mode not in MODES:
            raise UnknownNameError("cache mode", mode, MODES)
        self.model = model
        self.mode = mode
        self.store = store if isinstance(store, CacheStore) else (CacheStore(store) if mode != "off" else None)
        self.identity = identity_of(model)
        self.calls = self.hits = self.misses = self.writes = 0
        self._occurrences: dict[str, int] = {}
        self._lock = threading.Lock()

    # the Model protocol
    @property
    def name(self) -> str:
        return self.model.name

    @property
    def capabilities(self) -> Capabilities:
        return self.model.capabilities

    def cache_identity(self) -> dict:
        return dict(self.identity)

    def config(self) -> dict:
        inner = self.model.config() if hasattr(self.model, "config") else {"model": self.name}
        return {**inner, "cache": self.mode, "cache_path": str(self.store.path) if self.store else None}

    def __repr__(self) -> str:
        return f"CachedModel({self.model!r}, mode={self.mode!r}, path={str(self.store.path) if self.store else None!r})"

    def reset_occurrences(self) -> None:
        """Start counting identical sampled requests afresh (a new run in the same process)."""
        with self._lock:
            self._occurrences.clear()

    def stats(self) -> dict:
        return {"mode": self.mode, "calls": self.calls, "hits": self.hits, "misses": self.misses, "writes": self.writes}

    def _record(self, messages, params) -> dict:
        occurrence = 0
        if is_sampled(params):
            base = request_record(self.identity, messages, params)["key"]
            with self._lock:
                occurrence = self._occurrences.get(base, 0)
                self._occurrences[base] = occurrence + 1
        return request_record(self.identity, messages, params, occurrence)

    def complete(self, messages: list[Message], params: GenerationParams = GenerationParams()) -> Completion:
        if self.mode == "off" or self.store is None:
            with self._lock:
                self.calls += 1
            return self.model.complete(messages, params)
        t0 = time.perf_counter()
        rec = self._record(messages, params)
        if self.mode in ("read", "readwrite"):
            hit = self.store.get(rec["key"])
            if hit is not None:
                with self._lock:
                    self.hits += 1
                c = completion_from_dict(hit, cached=True, latency_s=time.perf_counter() - t0)
                c.meta["cache"] = "hit"
                return c
            with self._lock:
                self.misses += 1
        with self._lock:
            self.calls += 1
        comp = self.model.complete(messages, params)  # errors propagate and are not cached
        if self.mode in ("write", "readwrite"):
            self.store.put(rec, comp)
            with self._lock:
                self.writes += 1
        comp.meta.setdefault("cache", "miss" if self.mode != "write" else "write")
        return comp


def with_cache(model, cache: str = "off", path: str | Path | None = None):
    """``model`` wrapped for ``cache`` mode (``off`` returns it unchanged)."""
    if cache not in MODES:
        raise UnknownNameError("cache mode", cache, MODES)
    if cache == "off":
        return model
    return CachedModel(model, CacheStore(path), cache)
