"""Keeping API keys out of everything quarc writes: reprs, configs, logs, errors, cache keys.

A key is held in a :class:`Secret`, whose ``repr``/``str`` never show it; :func:`redact` scrubs
a text of known secrets and of anything shaped like a provider key (providers echo part of a
wrong key in their 401 messages); :func:`public_url` drops credentials from a URL.

Secrets are taken out once, where a configuration is recorded (:func:`public_url`,
:func:`public_options`); both also *remember* what they took out (a URL's password and
``user:password``, query values and option values under credential-like names), and every
file writer passes its text through :func:`scrub_known` as a last guard (:mod:`quarc.files`).
The memory is per process: a worker that builds a model from the URL remembers it too.
"""

from __future__ import annotations

import base64
import re
import threading
from urllib.parse import parse_qsl, quote, unquote, urlencode, urlsplit, urlunsplit

MASK = "***"
#: Shapes of provider keys: OpenAI (sk-..., sk-proj-...), Anthropic (sk-ant-...), bearer tokens,
#: hex/base64 strings of 32+ characters. Over-redacting a log line is harmless.
_KEY_SHAPES = re.compile(
    r"(?:\bsk-[A-Za-z0-9_\-*.]{6,}|\bBearer\s+[A-Za-z0-9_\-.=:+/]{8,}|\b[A-Za-z0-9_\-]{40,}\b)"
)
_SECRET_QUERY = re.compile(r"key|token|secret|sig|passw|pwd|auth|credential|session", re.IGNORECASE)
#: Names (of options, config fields, query parameters) whose values are credentials.
SECRET_NAME = re.compile(r"key|token|secret|passw|pwd|auth|credential|cookie|session|bearer|signature",
                         re.IGNORECASE)
#: Names that sound secret but hold none: the key's variable, whether one was set, token counts.
_HARMLESS_NAME = re.compile(r"^(?:api_)?key_env$|^api_key_set$|tokens", re.IGNORECASE)
#: Shorter keys are not remembered (they would be scrubbed from every text that holds them).
_MIN_SECRET = 4
#: Credentials found in URLs and options are remembered from this length: a short password
#: ("admin") is still taken out of its URL, but scrubbing every "admin" from a trace would do harm.
_MIN_FOUND = 8

_known: set[str] = set()
_lock = threading.Lock()


class Secret:
    """A string that does not print. ``reveal()`` is the only way to read it."""

    __slots__ = ("_value",)

    def __init__(self, value: str):
        self._value = value
        _remember(value, _MIN_SECRET)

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


def _remember(value, min_len: int = _MIN_FOUND) -> None:
    if isinstance(value, str) and len(value) >= min_len:
        with _lock:
            _known.add(value)


def secret_name(name) -> bool:
    """Whether an option, field or query parameter called ``name`` holds a credential."""
    n = str(name)
    return bool(SECRET_NAME.search(n)) and not _HARMLESS_NAME.search(n)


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


def scrub_known(text: str) -> str:
    """``text`` with every secret this process knows replaced by ``***`` (nothing else changes:
    a digest or a long identifier stays as it is). The last guard of every file writer."""
    if not text:
        return text
    with _lock:
        known = [k for k in _known if k in text]
    for k in sorted(known, key=len, reverse=True):
        text = text.replace(k, MASK)
    return text


def register_url(url: str | None) -> None:
    """Remember the credentials ``url`` carries (password, ``user:password``, credential-like
    query values), so that :func:`scrub_known` takes them out of any text."""
    if not url or not isinstance(url, str):
        return
    try:
        parts = urlsplit(url)
        password = parts.password
    except ValueError:
        return
    if password:
        _remember(password)
        _remember(unquote(password))
        userinfo = parts.netloc.rpartition("@")[0]
        for u in {userinfo, unquote(userinfo)}:
            _remember(u)
            _remember(base64.b64encode(u.encode()).decode())  # as an Authorization: Basic header holds it
    for k, v in parse_qsl(parts.query, keep_blank_values=True):
        if _SECRET_QUERY.search(k):
            _remember(v)
            _remember(quote(v, safe=""))


def public_url(url: str | None) -> str | None:
    """``url`` without user:password and without query parameters that look like credentials
    (which are remembered: :func:`register_url`)."""
    if not url:
        return url
    register_url(url)
    parts = urlsplit(url)
    host = parts.hostname or ""
    netloc = f"[{host}]" if ":" in host else host
    if parts.port:
        netloc += f":{parts.port}"
    query = urlencode([(k, v if not _SECRET_QUERY.search(k) else MASK) for k, v in parse_qsl(parts.query)], safe="*")
    return urlunsplit((parts.scheme, netloc, parts.path.rstrip("/"), query, ""))


_URL = re.compile(r"^[A-Za-z][A-Za-z0-9+.-]*://\S+$")


def public_options(obj, name: str = ""):
    """``obj`` (options, a configuration: dicts, lists, strings) fit to record: the value of
    every credential-like name (:func:`secret_name`) masked and remembered, URLs without their
    credentials, every string scrubbed of known secrets. Idempotent."""
    if isinstance(obj, dict):
        out = {}
        for k, v in obj.items():
            if secret_name(k) and v not in (None, "", False, MASK):
                _remember_all(v)
                out[k] = MASK
            else:
                out[k] = public_options(v, str(k))
        return out
    if isinstance(obj, (list, tuple)):
        return [public_options(v, name) for v in obj]
    if isinstance(obj, Secret):
        return masked(obj)
    if isinstance(obj, str):
        if _URL.match(obj):
            obj = public_url(obj) or obj
        return scrub_known(obj)
    return obj


def _remember_all(v) -> None:
    if isinstance(v, str):
        _remember(v)
    elif isinstance(v, dict):
        for x in v.values():
            _remember_all(x)
    elif isinstance(v, (list, tuple)):
        for x in v:
            _remember_all(x)
