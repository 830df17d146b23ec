"""Model backends by name, the capabilities of known models, and plugins.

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
with ``name``, ``capabilities`` and ``complete(messages, params)``.
"""

from __future__ import annotations

import difflib
import fnmatch
from collections.abc import Callable
from dataclasses import dataclass
from importlib import import_module, metadata

from quarc.errors import UnknownNameError
from quarc.models.base import Capabilities

DEFAULT_MODEL = "local"


@dataclass(frozen=True)
class ModelInfo:
    pattern: str
    capabilities: Capabilities
    system_role: bool = True  # the chat template takes a system message (else it is folded into the user turn)
    note: str = ""


#: Known models, first match wins (``fnmatch`` patterns on the model name, case-insensitive).
KNOWN_MODELS: list[ModelInfo] = [
    ModelInfo("gpt-4o-mini*", Capabilities(vision=True, max_context=128_000, structured_output=True), note="OpenAI"),
    ModelInfo("gpt-4o*", Capabilities(vision=True, max_context=128_000, structured_output=True),
              note="OpenAI; the paper's model"),
    ModelInfo("gpt-4.1*", Capabilities(vision=True, max_context=1_047_576, structured_output=True), note="OpenAI"),
    ModelInfo("gpt-4-turbo*", Capabilities(vision=True, max_context=128_000, structured_output=False), note="OpenAI"),
    ModelInfo("o4-mini*", Capabilities(vision=True, max_context=200_000, structured_output=True), note="OpenAI"),
    ModelInfo("*gemma-3-270m*", Capabilities(vision=False, max_context=32_768, structured_output=True), system_role=False,
              note="text only; no system role; llama.cpp grammars"),
    ModelInfo("*gemma*", Capabilities(vision=False, max_context=8_192, structured_output=False), system_role=False,
              note="Gemma chat templates have no system role"),
    ModelInfo("*llava*", Capabilities(vision=True, max_context=4_096, structured_output=False)),
    ModelInfo("*qwen*vl*", Capabilities(vision=True, max_context=32_768, structured_output=False)),
]
#: For a model that is in no table: assume it takes images and a system message (a server that
#: cannot will say so in its error), and no structured output.
UNKNOWN = ModelInfo("*", Capabilities(vision=True, max_context=8_192, structured_output=False), note="unknown model")


def model_info(name: str) -> ModelInfo:
    low = name.lower()
    for info in KNOWN_MODELS:
        if fnmatch.fnmatchcase(low, info.pattern.lower()):
            return info
    return UNKNOWN


def capabilities_for(name: str) -> Capabilities:
    return model_info(name).capabilities


# --- backends -------------------------------------------------------------------------------
@dataclass
class Backend:
    name: str
    factory: str | Callable
    capabilities: Capabilities | None = None
    description: str = ""
    takes_argument: bool = False  # used as "name:argument"

    def load(self) -> Callable:
        if isinstance(self.factory, str):
            mod, _, attr = self.factory.partition(":")
            obj = import_module(mod)
            for part in attr.split("."):
                obj = getattr(obj, part)
            self.factory = obj
        return self.factory


def _local(arg=None, **options):
    from quarc.models.local import LocalModel
    from quarc.models.options import check_backend_options

    options = check_backend_options("local", options)
    if arg:
        options.setdefault("model_path", arg)
    return LocalModel(**options)


def _replay(arg=None, **options):
    from quarc.errors import QuarcError
    from quarc.models.options import check_backend_options
    from quarc.models.replay import ReplayModel

    options = check_backend_options("replay", options)
    if not arg:
        raise QuarcError("the replay backend needs a file: replay:<path to .sqlite or .jsonl>")
    return ReplayModel(arg, **options)


def _openai(arg=None, **options):
    from quarc.models.openai_compat import OpenAICompatModel
    from quarc.models.options import check_backend_options

    options = check_backend_options("openai", options)
    return OpenAICompatModel(arg, **options)


def _scripted(arg=None, **options):
    from quarc.models.options import check_backend_options
    from quarc.models.scripted import ScriptedModel

    options = check_backend_options("scripted", options)
    answers = options.pop("answers", None)
    if answers is None:
        answers = (arg or "").split("|") if arg else []
    return ScriptedModel(answers, **options)


_BACKENDS: dict[str, Backend] = {}
_plugins_loaded = False


def register(name: str, factory: str | Callable, capabilities: Capabilities | None = None, description: str = "",
             takes_argument: bool = True) -> None:
    """Add a backend: ``create(name)`` or ``create(f"{name}:{argument}")`` calls ``factory(argument, **options)``."""
    if ":" in name:
        raise ValueError("a backend name cannot contain ':'")
    _BACKENDS[name] = Backend(name, factory, capabilities, description, takes_argument)


register("local", _local, Capabilities(vision=False, max_context=32_768, structured_output=True),
         "embedded Gemma 3 270M (Q4_K_M) on llama.cpp: offline, no key, text only, grammars (the default)")
register("replay", _replay, Capabilities(vision=True, max_context=1_000_000, structured_output=True),
         "replay:<file> serves recorded answers (a cache .sqlite or a .jsonl export); unrecorded requests fail")
register("openai", _openai, None, "openai:<name>, or any other name: an OpenAI-compatible server (OpenAI with "
         "$OPENAI_API_KEY, or --base-url for vLLM, Ollama, LM Studio, llama.cpp)")
register("scripted", _scripted, Capabilities(vision=True, max_context=1_000_000, structured_output=False),
         "scripted:<a|b|c> answers a, then b, then c (tests)")


def _load_plugins() -> None:
    global _plugins_loaded
    if _plugins_loaded:
        return
    _plugins_loaded = True
    for ep in metadata.entry_points(group="quarc.models"):
        if ep.name not in _BACKENDS:
            _BACKENDS[ep.name] = Backend(ep.name, ep.value, None, f"plugin from {ep.value}", True)


def backends() -> list[Backend]:
    _load_plugins()
    return [_BACKENDS[n] for n in sorted(_BACKENDS)]


def _looks_like_typo(word: str) -> list[str]:
    return difflib.get_close_matches(word.lower(), list(_BACKENDS), n=3, cutoff=0.75)


_DEFAULTED = {"base_url", "api_key", "timeout", "max_retries", "backoff", "max_backoff", "key_env", "vision",
              "system_role", "max_context", "structured_output", "n_ctx", "n_threads", "seed", "model_path"}


def _resolve(spec: str, options: dict) -> tuple[str, str | None]:
    """The backend ``spec`` names and its argument, as :func:`create` reads them."""
    head, sep, arg = spec.partition(":")
    if sep and head == "openai":
        return "openai", arg
    if options.get("base_url"):  # a server of the user's: whatever it calls its models
        return "openai", spec
    if spec in _BACKENDS and not sep:
        return spec, None
    if sep and head in _BACKENDS and _BACKENDS[head].takes_argument:
        return head, arg
    if sep and head not in ("ft",) and _looks_like_typo(head):
        raise UnknownNameError("model backend", head, list(_BACKENDS))
    if not sep and _looks_like_typo(spec) and model_info(spec) is UNKNOWN:
        raise UnknownNameError("model", spec, list(_BACKENDS) + ["gpt-4o", "gpt-4o-mini", "gpt-4.1"])
    return "openai", spec


def _given(options: dict) -> dict:
    # None for a generic option means "the default" (as the command line passes them)
    return {k: v for k, v in options.items() if v is not None or k not in _DEFAULTED}


def create(spec: str = DEFAULT_MODEL, **options):
    """The model for ``spec`` (see the module docstring); ``options`` go to the backend's factory.

    OpenAI-compatible options: ``base_url``, ``api_key`` (else ``$OPENAI_API_KEY``), ``timeout``,
    ``max_retries``, ``backoff``, ``vision``, ``system_role``, ``grammar_field``,
    ``json_schema_style``, ``image_detail``, ``extra_body``. Local options: ``model_path``,
    ``n_ctx``, ``n_threads``, ``seed``, ``prefix_cache``. Replay options: ``model``.
    """
    _load_plugins()
    spec = (spec or DEFAULT_MODEL).strip()
    options = _given(options)
    name, arg = _resolve(spec, options)
    if name == "openai":
        return _openai(arg, **options)
    return _BACKENDS[name].load()(arg, **options)


def check_options(spec: str = DEFAULT_MODEL, **options) -> None:
    """Refuse (:class:`~quarc.errors.QuarcError`, one line) what :func:`create` would refuse of
    ``spec`` and ``options`` (an unknown backend, an unknown option, a value of the wrong type),
    without making the model: a run checks its model before its first episode. Options of a
    plugin backend are the plugin's to check."""
    from quarc.models.options import SCHEMAS, check_backend_options

    _load_plugins()
    spec = (spec or DEFAULT_MODEL).strip()
    options = _given(options)
    name, _ = _resolve(spec, options)
    if name in SCHEMAS:
        check_backend_options(name, options)


def create_cached(spec: str = DEFAULT_MODEL, cache: str = "off", cache_path=None, **options):
    """:func:`create`, wrapped in the model cache for ``cache`` in ``off|read|write|readwrite``."""
    from quarc.models.cache import with_cache

    return with_cache(create(spec, **options), cache, cache_path)
