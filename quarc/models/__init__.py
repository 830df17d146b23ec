"""Model backends behind one interface (:class:`quarc.models.base.Model`).

``create("local")`` is the embedded offline model, ``create("gpt-4o")`` OpenAI with
``$OPENAI_API_KEY``, ``create("NAME", base_url="http://127.0.0.1:8000/v1")`` any
OpenAI-compatible server, ``create("replay:run.sqlite")`` recorded answers;
``create_cached(spec, cache="readwrite")`` puts the SQLite cache in front. Everything but the
interface is imported on first use, so that ``import quarc.models`` stays cheap.
"""

from importlib import import_module

from quarc.models.base import (Capabilities, Completion, GenerationParams, Message, Model, ModelError,
                               ModelResponseError, ModelUnavailable)

_LAZY = {
    "create": "quarc.models.registry",
    "create_cached": "quarc.models.registry",
    "register": "quarc.models.registry",
    "backends": "quarc.models.registry",
    "BACKENDS": "quarc.models.registry",
    "capabilities_for": "quarc.models.catalogue",
    "model_info": "quarc.models.catalogue",
    "KNOWN_MODELS": "quarc.models.catalogue",
    "CachedModel": "quarc.models.cache",
    "CacheStore": "quarc.models.cache",
    "with_cache": "quarc.models.cache",
    "cache_key": "quarc.models.cache",
    "MODES": "quarc.models.cache",
    "ReplayModel": "quarc.models.replay",
    "OpenAICompatModel": "quarc.models.openai_compat",
    "LocalModel": "quarc.models.local",
    "ScriptedModel": "quarc.models.scripted",
    "RetryPolicy": "quarc.models.retry",
    "Secret": "quarc.models.secrets",
    "cost": "quarc.models.pricing",
    "price_table": "quarc.models.pricing",
}

__all__ = ["Capabilities", "Completion", "GenerationParams", "Message", "Model", "ModelError", "ModelResponseError",
           "ModelUnavailable", *_LAZY]


def __getattr__(name: str):
    if name in _LAZY:
        value = getattr(import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'quarc.models' has no attribute {name!r}")


def __dir__():
    return sorted(__all__)
