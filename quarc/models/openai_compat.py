"""Any OpenAI-compatible chat server through the official ``openai`` client.

``OpenAICompatModel("gpt-4o")`` talks to OpenAI with ``$OPENAI_API_KEY``;
``OpenAICompatModel("NAME", base_url="http://127.0.0.1:8000/v1")`` to vLLM, Ollama, LM Studio,
llama.cpp's server or a hosted provider (a local server needs no real key).

- Images go as base64 data URLs in the standard content-part format; a model that takes no
  images (per the capabilities table or ``vision=False``) gets the text only and the
  completion counts the images it dropped.
- Each attempt has a timeout, a deadline for the whole exchange (connect, headers and body
  together: a server that trickles its answer byte by byte is cut off at it, not only one that
  goes silent); 408/409/429/5xx answers, connection errors and timeouts are
  retried with exponential backoff and jitter, honouring ``Retry-After``. The client's own
  retries are off so that this policy is the only one.
- A missing key, a rejected key or an unreachable server raise :class:`ModelUnavailable` with
  what to do; a body that is not a chat completion raises :class:`ModelResponseError`.
- Constraints: ``{"json_schema": ...}`` is sent as ``response_format`` (OpenAI's structured
  outputs, or llama.cpp's ``json_object`` + ``schema`` with ``json_schema_style="llama.cpp"``);
  ``{"grammar": GBNF}`` is sent in the body field ``grammar_field`` (``"grammar"`` for
  llama.cpp's servers, the default when ``base_url`` is given; ``None`` for OpenAI, which has
  no grammars: the constraint is then left out and ``meta["constraint"]`` says so).
- Token usage is recorded per call and the cost computed from :mod:`quarc.models.pricing`.
- Requests go through the ``openai`` SDK's asynchronous client on the process's model loop
  (:mod:`quarc.models.aio`): ``complete()`` is called synchronously from an episode's thread,
  which waits without holding a core, so that many episodes of a process can be in flight
  (``quarc eval --concurrency K``). Every request of a model passes its
  :class:`~quarc.models.ratelimit.RateLimiter` (``rpm``, ``tpm``); a 429 pauses all of them for
  the server's ``Retry-After``.
- The key is held in a :class:`~quarc.models.secrets.Secret`: not in ``repr``, ``config()``,
  the cache identity, logs or error messages.
"""

from __future__ import annotations

import asyncio
import base64
import json
import logging
import os
import time
from urllib.parse import parse_qsl, urlsplit, urlunsplit

from quarc.models import aio
from quarc.models.base import (Capabilities, Completion, GenerationParams, Message, ModelError, ModelResponseError,
                               ModelUnavailable, fold_system)
from quarc.models.catalogue import model_info
from quarc.models.pricing import cost
from quarc.models.options import check_backend_options
from quarc.models.ratelimit import RateLimiter
from quarc.models.retry import Retryable, RetryPolicy, parse_retry_after, retry_call_async
from quarc.models.secrets import Secret, masked, public_options, public_url, redact

log = logging.getLogger("quarc.models.openai")

OPENAI_URL = "https://api.openai.com/v1"
KEY_ENV = "OPENAI_API_KEY"
BASE_URL_ENV = "OPENAI_BASE_URL"
#: Sent as the key to servers that need none (the client insists on a value).
NO_KEY = "no-key-needed"
_RETRY_STATUS = {408, 409, 425, 429}
#: Tokens an image is taken to cost before the server says (a 960x540 frame at OpenAI's high detail).
_IMAGE_TOKENS_ESTIMATE = 1105


def _mime(data: bytes) -> str:
    if data[:8] == b"\x89PNG\r\n\x1a\n":
        return "image/png"
    if data[:3] == b"\xff\xd8\xff":
        return "image/jpeg"
    if data[:4] == b"RIFF" and data[8:12] == b"WEBP":
        return "image/webp"
    if data[:6] in (b"GIF87a", b"GIF89a"):
        return "image/gif"
    return "image/png"


def data_url(image: bytes) -> str:
    return f"data:{_mime(image)};base64,{base64.b64encode(image).decode('ascii')}"


class OpenAICompatModel:
    """One model on one OpenAI-compatible server. Thread-safe (the client is)."""

    def __init__(self, model: str, base_url: str | None = None, api_key: str | Secret | None = None, *,
                 timeout: float = 120.0, max_retries: int = 4, backoff: float = 0.5, max_backoff: float = 30.0,
                 vision: bool | None = None, max_context: int | None = None, structured_output: bool | None = None,
                 system_role: bool | None = None, grammar_field: str | None = "auto",
                 json_schema_style: str = "openai", image_detail: str | None = None,
                 max_tokens_field: str | None = None, extra_body: dict | None = None,
                 organization: str | None = None, key_env: str = KEY_ENV, rpm: int | None = None,
                 tpm: int | None = None, pause_file: str | None = None, sleep=None, rng=None):
        if not model:
            raise ModelUnavailable("an OpenAI-compatible model needs a model name")
        self.name = model
        url = base_url or os.environ.get(BASE_URL_ENV) or None
        self.official = url is None or public_url(url) == OPENAI_URL  # (public_url remembers its credentials)
        # a query (``?api_key=...``) is sent with every request, not glued before the request's path
        parts = urlsplit(url or OPENAI_URL)
        self.base_url = urlunsplit(parts._replace(query="", fragment="")).rstrip("/")
        self._query = dict(parse_qsl(parts.query, keep_blank_values=True))
        key = api_key if isinstance(api_key, Secret) else Secret(api_key or os.environ.get(key_env) or "")
        if not key and self.official:
            raise ModelUnavailable(
                f"model {model!r} is served by OpenAI and needs an API key: set ${key_env} "
                f"(export {key_env}=...), or pass --base-url URL for a local OpenAI-compatible server "
                "(no key needed), or use --model local for the embedded offline model")
        self._key = key
        self._key_env = key_env
        info = model_info(model)
        caps = info.capabilities
        self.capabilities = Capabilities(
            vision=caps.vision if vision is None else bool(vision),
            max_context=caps.max_context if max_context is None else int(max_context),
            structured_output=caps.structured_output if structured_output is None else bool(structured_output),
        )
        self.system_role = info.system_role if system_role is None else bool(system_role)
        self.grammar_field = (None if self.official else "grammar") if grammar_field == "auto" else grammar_field
        if json_schema_style not in ("openai", "llama.cpp"):
            raise ModelError("json_schema_style must be 'openai' or 'llama.cpp'")
        self.json_schema_style = json_schema_style
        self.image_detail = image_detail
        self.max_tokens_field = max_tokens_field or ("max_completion_tokens" if self.official else "max_tokens")
        self.extra_body = dict(extra_body or {})
        self.organization = organization
        self.timeout = float(timeout)
        self.policy = RetryPolicy(max_retries=int(max_retries), base_delay=float(backoff), max_delay=float(max_backoff))
        self._rng = rng
        self._client = None
        self.calls = 0
        if sleep is None:
            self._sleep, clock = None, time.monotonic  # asyncio.sleep, on the model loop
        else:  # tests: waits are recorded, not slept, and the limiter's clock moves by them
            self._skipped = 0.0

            def fake_sleep(d: float) -> None:
                sleep(d)
                self._skipped += d

            self._sleep, clock = fake_sleep, (lambda: time.monotonic() + self._skipped)
        self.limiter = RateLimiter(rpm, tpm, clock=clock, sleep=self._sleep, pause_file=pause_file)

    # --- identity, config, repr (never the key) --------------------------------------------
    def __repr__(self) -> str:
        return (f"OpenAICompatModel(model={self.name!r}, base_url={public_url(self.base_url)!r}, "
                f"api_key={masked(self._key)!r})")

    __str__ = __repr__

    def cache_identity(self) -> dict:
        return {"backend": "openai-compatible", "model": self.name, "base_url": public_url(self.base_url),
                "vision": self.capabilities.vision, "system_role": self.system_role,
                "grammar_field": self.grammar_field, "json_schema_style": self.json_schema_style,
                "image_detail": self.image_detail, "extra_body": public_options(self.extra_body)}

    def config(self) -> dict:
        """The settings, fit to save in a report: the key shows as ``***`` (set) or ``None``."""
        return {"backend": "openai-compatible", "model": self.name, "base_url": public_url(self.base_url),
                "api_key": masked(self._key), "api_key_env": self._key_env, "timeout_s": self.timeout,
                "max_retries": self.policy.max_retries, "backoff_s": self.policy.base_delay,
                "vision": self.capabilities.vision, "max_context": self.capabilities.max_context,
                "structured_output": self.capabilities.structured_output, "system_role": self.system_role,
                "grammar_field": self.grammar_field, "json_schema_style": self.json_schema_style}

    def __getstate__(self):
        raise TypeError("an OpenAICompatModel holds a key and is not pickled; create one per process")

    # --- the client ------------------------------------------------------------------------
    def client(self):
        if self._client is None:
            try:
                import openai  # heavy, and an extra: only when a request is made
            except ImportError:
                raise ModelUnavailable("the OpenAI-compatible backend needs the openai package: "
                                       "pip install 'quarc[models]'") from None
            self._client = openai.AsyncOpenAI(api_key=self._key.reveal() or NO_KEY, base_url=self.base_url,
                                              organization=self.organization, timeout=self.timeout, max_retries=0,
                                              default_query=self._query or None)
        return self._client

    def check(self, timeout: float | None = None) -> list[str]:
        """The server's model ids (GET /models) within ``timeout`` s for the whole exchange (default:
        the model's timeout, at most 10 s); :class:`ModelUnavailable` when it cannot be reached in time."""
        import openai  # heavy, and an extra: ModelUnavailable from client() when it is missing

        limit = min(self.timeout, 10.0) if timeout is None else float(timeout)

        async def models() -> list[str]:
            page = await asyncio.wait_for(self.client().with_options(timeout=limit).models.list(), limit)
            return [m.id for m in page.data]

        self.client()
        try:
            return aio.run(models())
        except (TimeoutError, openai.APITimeoutError):
            raise ModelUnavailable(f"no answer from the model server at {public_url(self.base_url)} within "
                                   f"{limit:g} s (GET /models)") from None
        except openai.AuthenticationError as e:
            raise self._auth_error(e) from None
        except openai.APIConnectionError as e:
            raise ModelUnavailable(f"cannot reach the model server at {public_url(self.base_url)}: "
                                   f"{redact(str(e))}") from None
        except openai.APIStatusError as e:
            raise ModelResponseError(f"{public_url(self.base_url)}/models answered {e.status_code}: "
                                     f"{redact(str(e))[:300]}") from None

    # --- the request -----------------------------------------------------------------------
    def _content(self, m: Message):
        if not m.images or not self.capabilities.vision:
            return m.text
        parts: list[dict] = [{"type": "text", "text": m.text}]
        for img in m.images:
            url = {"url": data_url(bytes(img))}
            if self.image_detail:
                url["detail"] = self.image_detail
            parts.append({"type": "image_url", "image_url": url})
        return parts

    def request(self, messages: list[Message], params: GenerationParams) -> tuple[dict, dict]:
        """The keyword arguments for ``chat.completions.create`` and what was left out (for ``meta``)."""
        msgs = list(messages) if self.system_role else fold_system(list(messages))
        dropped = 0 if self.capabilities.vision else sum(len(m.images) for m in msgs)
        body: dict = {
            "model": self.name,
            "messages": [{"role": m.role, "content": self._content(m)} for m in msgs],
            "temperature": float(params.temperature),
            self.max_tokens_field: int(params.max_tokens),
        }
        if params.seed is not None:
            body["seed"] = int(params.seed)
        if params.stop:
            body["stop"] = list(params.stop)
        extra = dict(self.extra_body)
        notes: dict = {"images_dropped": dropped}
        c = params.constraint or {}
        if "json_schema" in c:
            schema = c["json_schema"]
            if self.json_schema_style == "llama.cpp":
                body["response_format"] = {"type": "json_object", "schema": schema}
            else:
                body["response_format"] = {"type": "json_schema",
                                           "json_schema": {"name": c.get("name", "answer"), "schema": schema,
                                                           "strict": bool(c.get("strict", True))}}
            notes["constraint"] = "json_schema"
        elif "grammar" in c:
            if self.grammar_field:
                extra[self.grammar_field] = c["grammar"]
                notes["constraint"] = "grammar"
            else:
                notes["constraint"] = "ignored: this server takes no grammar (grammar_field=None)"
        if extra:
            body["extra_body"] = extra
        return body, notes

    def _auth_error(self, e) -> ModelUnavailable:
        url = public_url(self.base_url)
        if self._key:
            return ModelUnavailable(f"the model server at {url} rejected the API key ({e.status_code}); check "
                                    f"${self._key_env}: {redact(str(e))[:300]}")
        return ModelUnavailable(f"the model server at {url} requires an API key ({e.status_code}): set "
                                f"${self._key_env}")

    async def _attempt(self, body: dict, tokens: int):
        client = self.client()  # ModelUnavailable when the openai package is missing
        import openai  # loaded by client() just above

        url = public_url(self.base_url)
        entry = await self.limiter.acquire(tokens)
        try:  # the timeout bounds the whole exchange, however slowly the bytes come
            resp = await asyncio.wait_for(client.chat.completions.create(**body), self.timeout)
            usage = getattr(resp, "usage", None)
            if usage is not None and getattr(usage, "total_tokens", None) is not None:
                self.limiter.settle(entry, usage.total_tokens)
            return resp
        except (TimeoutError, openai.APITimeoutError):
            raise Retryable(f"no answer from {url} within {self.timeout:g} s", kind="timeout") from None
        except openai.APIConnectionError as e:
            cause = e.__cause__ or e.__context__
            raise Retryable(f"connection to {url} failed: {redact(str(cause or e))[:200]}", kind="connection") from None
        except (openai.AuthenticationError, openai.PermissionDeniedError) as e:
            raise self._auth_error(e) from None
        except openai.APIStatusError as e:
            status = e.status_code
            msg = f"{url} answered HTTP {status}: {redact(str(e))[:300]}"
            if status in _RETRY_STATUS or status >= 500:
                raise Retryable(msg, parse_retry_after(getattr(e.response, "headers", None)), kind=str(status)) from None
            if status == 404:
                msg += f" (check the model name {self.name!r} and that --base-url ends in /v1)"
            raise ModelResponseError(msg) from None
        except openai.APIResponseValidationError as e:
            raise ModelResponseError(f"{url} sent a body that is not a chat completion: {redact(str(e))[:200]}") from None
        except openai.OpenAIError as e:
            raise ModelResponseError(f"{url}: {type(e).__name__}: {redact(str(e))[:300]}") from None
        except (ValueError, TypeError, KeyError) as e:  # JSON that does not decode, bodies of the wrong shape
            raise ModelResponseError(f"{url} sent a body that is not a chat completion: "
                                     f"{type(e).__name__}: {redact(str(e))[:200]}") from None

    def _on_retryable(self, e: Retryable, wait: float) -> None:
        """A 429 stops every request of this model, for the server's delay (else the backoff's)."""
        if e.kind == "429":
            self.limiter.pause(e.retry_after if e.retry_after is not None else wait)

    async def _call(self, body: dict, tokens: int):
        def on_retry(n: int, e: Retryable, wait: float) -> None:
            log.warning("model %s: %s; retry %d/%d in %.2f s", self.name, redact(str(e)), n,
                        self.policy.max_retries, wait)

        kw = {"sleep": self._sleep or asyncio.sleep, "on_retry": on_retry, "on_retryable": self._on_retryable}
        if self._rng is not None:
            kw["rng"] = self._rng
        t0 = time.perf_counter()  # timed here, not around the wait of the episode's thread for a core after it
        resp, retries = await retry_call_async(lambda: self._attempt(body, tokens), self.policy, **kw)
        return resp, retries, time.perf_counter() - t0

    def complete(self, messages: list[Message], params: GenerationParams = GenerationParams()) -> Completion:
        body, notes = self.request(messages, params)
        self.calls += 1
        tokens = (sum(len(m.text) for m in messages) // 4 + int(params.max_tokens)
                  + _IMAGE_TOKENS_ESTIMATE * sum(len(m.images) for m in messages) * (notes["images_dropped"] == 0))
        try:
            resp, retries, latency = aio.run(self._call(body, tokens))
        except Retryable as e:
            n = getattr(e, "retries", self.policy.max_retries)
            err = ModelUnavailable if e.kind in ("timeout", "connection") else ModelResponseError
            raise err(f"model {self.name!r}: {redact(str(e))} (gave up after {n} retr{'y' if n == 1 else 'ies'})") from None
        text, finish, usage = self._read(resp)
        p_tok = int(getattr(usage, "prompt_tokens", 0) or 0)
        c_tok = int(getattr(usage, "completion_tokens", 0) or 0)
        details = getattr(usage, "prompt_tokens_details", None)
        cached_tok = int(getattr(details, "cached_tokens", 0) or 0) if details is not None else 0
        meta = {"backend": "openai-compatible", "base_url": public_url(self.base_url), "finish_reason": finish}
        if usage is None:
            meta["usage"] = "not reported by the server"
        if cached_tok:
            meta["cached_prompt_tokens"] = cached_tok
        if "constraint" in notes:
            meta["constraint"] = notes["constraint"]
        return Completion(text=text, model=str(getattr(resp, "model", None) or self.name), prompt_tokens=p_tok,
                          completion_tokens=c_tok, latency_s=latency, cost_usd=cost(self.name, p_tok, c_tok, cached_tok),
                          images_dropped=notes["images_dropped"], retries=retries, meta=meta)

    def _read(self, resp):
        url = public_url(self.base_url)
        if isinstance(resp, (str, bytes)) or resp is None:
            head = resp[:80] if resp else resp
            raise ModelResponseError(f"{url} sent a body that is not a chat completion: {redact(repr(head))}")
        choices = getattr(resp, "choices", None)
        if not isinstance(choices, list) or not choices:
            raise ModelResponseError(f"{url} sent a completion without choices: {redact(_short(resp))}")
        msg = getattr(choices[0], "message", None)
        if msg is None:
            raise ModelResponseError(f"{url} sent a choice without a message: {redact(_short(resp))}")
        text = getattr(msg, "content", None)
        finish = getattr(choices[0], "finish_reason", None)
        if text is None:  # a refusal or a tool call: an empty answer, which the planner records as unreadable
            refusal = getattr(msg, "refusal", None)
            text, finish = "", (f"refusal: {refusal}" if refusal else finish)
        if not isinstance(text, str):
            raise ModelResponseError(f"{url} sent message content that is not text: {redact(_short(text))}")
        return text, finish, getattr(resp, "usage", None)


def _short(obj) -> str:
    try:
        s = obj.model_dump_json() if hasattr(obj, "model_dump_json") else json.dumps(obj, default=str)
    except Exception:  # noqa: BLE001 - only for a message
        s = repr(obj)
    return s[:200]


def make(arg: str | None = None, **options) -> OpenAICompatModel:
    """The ``openai`` backend: ``openai:<name>``, or any model name the registry does not know."""
    options = check_backend_options("openai", options)
    return OpenAICompatModel(arg, **options)
