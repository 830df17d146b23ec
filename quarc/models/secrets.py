"""Keeping API keys out of everything quarc writes: reprs, configs, logs, errors, cache keys.

A key is held in a :class:`Secret`, whose ``repr``/``str`` never show it; :func:`redact` scrubs
a text of known secrets and of anything shaped like a provider key (providers echo part of a
wrong key in their 401 messages); :func:`public_url` drops credentials from a URL.
"""

from __future__ import annotations

import re
import threading
from urllib.parse import parse_qsl, urlencode, urlsplit, urlunsplit

MASK = "***"
#: Shapes of provider keys: OpenAI (sk-..., sk-proj-...), Anthropic (sk-ant-...), bearer tokens,
#: hex/base64 strings of 32+ characters. Over-redacting a log line is harmless.
_KEY_SHAPES = re.compile(
    r"(?:\bsk-[A-Za-z0-9_\-*.]{6,}|\bBearer\s+[A-Za-z0-9_\-.=:+/]{8,}|\b[A-Za-z0-9_\-]{40,}\b)"
)
_SECRET_QUERY = re.compile(r"key|token|secret|sig|password|auth", re.IGNORECASE)

_known: set[str] = set()
_lock = threading.Lock()


class Secret:
    """A string that does not print. ``reveal()`` is the only way to read it."""

    __slots__ = ("_value",)

    def __init__(self, value: str):
        self._value = value
        if value and len(value) >= 4:
            with _lock:
                _known.add(value)

    def reveal(self) -> str:
        return self._value

    def __bool__(self) -> bool:
        return bool(self._value)

    def __repr__(self) -> str:
        return "Secret('***')" if self._value else "Secret('')"

    __str__ = __repr__

    def __reduce__(self):  # never pickled or copied into a saved config
        raise TypeError("a Secret cannot be pickled")

    def __eq__(self, other) -> bool:
        return isinstance(other, Secret) and other._value == self._value

    def __hash__(self) -> int:
        return hash(("Secret", len(self._value)))


def masked(secret: Secret | str | None) -> str | None:
    """What a config or report shows for a key: ``"***"`` when set, ``None`` when not."""
    if secret is None:
        return None
    value = secret.reveal() if isinstance(secret, Secret) else secret
    return MASK if value else None


def is_known_secret(text: str) -> bool:
    """Whether ``text`` contains a secret held in a :class:`Secret` in this process."""
    with _lock:
        return any(k in text for k in _known)


def redact(text: str) -> str:
    """``text`` with every known secret and every key-shaped token replaced by ``***``."""
    if not text:
        return text
    with _lock:
        known = sorted(_known, key=len, reverse=True)
    for k in known:
        if k in text:
            text = text.replace(k, MASK)
    return _KEY_SHAPES.sub(lambda m: ("Bearer " + MASK) if m.group(0).startswith("Bearer") else MASK, text)


def public_url(url: str | None) -> str | None:
    """``url`` without user:password and without query parameters that look like credentials."""
    if not url:
        return url
    parts = urlsplit(url)
    host = parts.hostname or ""
    netloc = f"[{host}]" if ":" in host else host
    if parts.port:
        netloc += f":{parts.port}"
    query = urlencode([(k, v if not _SECRET_QUERY.search(k) else MASK) for k, v in parse_qsl(parts.query)], safe="*")
    return urlunsplit((parts.scheme, netloc, parts.path.rstrip("/"), query, ""))
