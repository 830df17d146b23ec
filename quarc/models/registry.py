"""Model backends by name (:data:`BACKENDS`, entry-point group ``quarc.models``), and ``create``.

``create(spec, **options)``:

- ``local``: the embedded Gemma 3 270M on llama.cpp, the offline default;
- ``replay:<path>``: recorded answers from a cache database or a JSONL export;
- ``openai:<name>``: an OpenAI-compatible model, explicitly;
- a registered plugin name, or ``<plugin>:<argument>``;
- any other name: an OpenAI-compatible model (``base_url``/``api_key`` options; the key is
  read from ``$OPENAI_API_KEY`` when not given). Without ``base_url``, a name that looks like a
  typo of a backend (``lcoal``, ``replya:x``) gets "did you mean" instead of a request to OpenAI.

Plugins: ``register("name", factory, capabilities)`` or an entry point in the ``quarc.models``
group whose value is ``"module:factory"``; ``factory(argument, **options)`` returns an object
with ``name``, ``capabilities`` and ``complete(messages, params)``. The built-in backends are
registered the same way, by ``"module:make"``, so this module imports none of them.
"""

from __future__ import annotations

import difflib
from collections.abc import Callable
from dataclasses import dataclass

from quarc.errors import UnknownNameError
from quarc.models.base import Capabilities
from quarc.models.cache import with_cache
from quarc.models.catalogue import UNKNOWN, model_info
from quarc.models.options import SCHEMAS, check_backend_options
from quarc.registry import Registry

DEFAULT_MODEL = "local"

BACKENDS = Registry("model backend", group="quarc.models")


@dataclass(frozen=True)
class Backend:
    """What ``quarc models list`` shows of a backend."""

    name: str
    description: str
    capabilities: Capabilities | None
    takes_argument: bool


def register(name: str, factory: str | Callable, capabilities: Capabilities | None = None, description: str = "",
             takes_argument: bool = True) -> None:
    """Add a backend: ``create(name)`` or ``create(f"{name}:{argument}")`` calls ``factory(argument, **options)``."""
    if ":" in name:
        raise ValueError("a backend name cannot contain ':'")
    BACKENDS.register(name, factory, capabilities=capabilities, description=description, takes_argument=takes_argument)


register("local", "quarc.models.local:make", Capabilities(vision=False, max_context=32_768, structured_output=True),
         "embedded Gemma 3 270M (Q4_K_M) on llama.cpp: offline, no key, text only, grammars (the default)")
register("replay", "quarc.models.replay:make", Capabilities(vision=True, max_context=1_000_000, structured_output=True),
         "replay:<file> serves recorded answers (a cache .sqlite or a .jsonl export); unrecorded requests fail")
register("openai", "quarc.models.openai_compat:make", None, "openai:<name>, or any other name: an OpenAI-compatible "
         "server (OpenAI with $OPENAI_API_KEY, or --base-url for vLLM, Ollama, LM Studio, llama.cpp)")
register("scripted", "quarc.models.scripted:make", Capabilities(vision=True, max_context=1_000_000, structured_output=False),
         "scripted:<a|b|c> answers a, then b, then c (tests)")


def default_constrain(spec: str | None) -> bool:
    """Whether answers are grammar-constrained when the run does not say: on for the embedded
    model (``local`` and ``local:<argument>``; no spec is the default model), off for every other
    backend. ``quarc eval`` and ``quarc models try`` both decide by this."""
    return (spec or DEFAULT_MODEL).partition(":")[0] == "local"


def backends() -> list[Backend]:
    return [Backend(e.name, e.description, e.meta.get("capabilities"), e.meta.get("takes_argument", True))
            for e in BACKENDS.entries()]


def _looks_like_typo(word: str) -> list[str]:
    return difflib.get_close_matches(word.lower(), BACKENDS.names(), n=3, cutoff=0.75)


_DEFAULTED = {"base_url", "api_key", "timeout", "max_retries", "backoff", "max_backoff", "key_env", "vision",
              "system_role", "max_context", "structured_output", "n_ctx", "n_threads", "seed", "model_path"}


def _resolve(spec: str, options: dict) -> tuple[str, str | None]:
    """The backend ``spec`` names and its argument, as :func:`create` reads them."""
    head, sep, arg = spec.partition(":")
    if sep and head == "openai":
        return "openai", arg
    if options.get("base_url"):  # a server of the user's: whatever it calls its models
        return "openai", spec
    if spec in BACKENDS and not sep:
        return spec, None
    if sep and head in BACKENDS and BACKENDS.entry(head).meta.get("takes_argument", True):
        return head, arg
    if sep and head not in ("ft",) and _looks_like_typo(head):
        raise UnknownNameError("model backend", head, BACKENDS.names())
    if not sep and _looks_like_typo(spec) and model_info(spec) is UNKNOWN:
        raise UnknownNameError("model", spec, BACKENDS.names() + ["gpt-4o", "gpt-4o-mini", "gpt-4.1"])
    return "openai", spec


def _given(options: dict) -> dict:
    # None for a generic option means "the default" (as the command line passes them)
    return {k: v for k, v in options.items() if v is not None or k not in _DEFAULTED}


def create(spec: str = DEFAULT_MODEL, **options):
    """The model for ``spec`` (see the module docstring); ``options`` go to the backend's factory,
    which checks them against its schema (:mod:`quarc.models.options`).

    OpenAI-compatible options: ``base_url``, ``api_key`` (else ``$OPENAI_API_KEY``), ``timeout``,
    ``max_retries``, ``backoff``, ``vision``, ``system_role``, ``grammar_field``,
    ``json_schema_style``, ``image_detail``, ``extra_body``. Local options: ``model_path``,
    ``n_ctx``, ``n_threads``, ``seed``, ``prefix_cache``. Replay options: ``model``.
    """
    spec = (spec or DEFAULT_MODEL).strip()
    options = _given(options)
    name, arg = _resolve(spec, options)
    return BACKENDS.create(name, arg, **options)


def backend_name(spec: str = DEFAULT_MODEL, **options) -> str:
    """The backend :func:`create` would use for ``spec`` (``openai``, ``local``, ``replay``, ...)."""
    return _resolve((spec or DEFAULT_MODEL).strip(), _given(options))[0]


def check_options(spec: str = DEFAULT_MODEL, **options) -> None:
    """Refuse (:class:`~quarc.errors.QuarcError`, one line) what :func:`create` would refuse of
    ``spec`` and ``options`` (an unknown backend, an unknown option, a value of the wrong type),
    without making the model: a run checks its model before its first episode. Options of a
    plugin backend are the plugin's to check."""
    spec = (spec or DEFAULT_MODEL).strip()
    options = _given(options)
    name, _ = _resolve(spec, options)
    if name in SCHEMAS:
        check_backend_options(name, options)


def create_cached(spec: str = DEFAULT_MODEL, cache: str = "off", cache_path=None, **options):
    """:func:`create`, wrapped in the model cache for ``cache`` in ``off|read|write|readwrite``."""
    return with_cache(create(spec, **options), cache, cache_path)
