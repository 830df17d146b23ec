"""Model backends behind one interface (:class:`quarc.models.base.Model`).

``create("local")`` is the embedded offline model, ``create("gpt-4o")`` OpenAI with
``$OPENAI_API_KEY``, ``create("NAME", base_url="http://127.0.0.1:8000/v1")`` any
OpenAI-compatible server, ``create("replay:run.sqlite")`` recorded answers;
``create_cached(spec, cache="readwrite")`` puts the SQLite cache in front. Everything but the
interface is imported on first use, so that ``import quarc.models`` stays cheap.
"""

import os as _os

# llama.cpp's CPU threads (OpenMP) sleep instead of spinning while they wait: on a machine whose
# cores are shared (parallel workers, a simulator) spinning made the embedded model 3-6x slower.
# libgomp reads this once when it loads, so it is set before anything can import llama_cpp; a
# value already in the environment is kept. See quarc.models.local._passive_openmp.
_os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

from quarc.models.base import (Capabilities,  # noqa: E402 Completion, GenerationParams, Message, Model, ModelError,
                               ModelResponseError, ModelUnavailable)

_LAZY = {
    "create": "quarc.models.registry",
    "create_cached": "quarc.models.registry",
    "register": "quarc.models.registry",
    "backends": "quarc.models.registry",
    "capabilities_for": "quarc.models.registry",
    "model_info": "quarc.models.registry",
    "KNOWN_MODELS": "quarc.models.registry",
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
        from importlib import import_module

        value = getattr(import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'quarc.models' has no attribute {name!r}")


def __dir__():
    return sorted(__all__)
