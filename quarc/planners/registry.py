"""Registry of planners by name, with entry-point plugins and "did you mean" on unknown names."""

from __future__ import annotations

from collections.abc import Callable
from importlib import import_module, metadata

from quarc.errors import UnknownNameError

_FACTORIES: dict[str, str | Callable] = {
    "reference": "quarc.planners.scripted:ReferencePlanner",
    "oracle": "quarc.planners.oracle:OraclePlanner",
}
_DESCRIPTIONS: dict[str, str] = {
    "reference": "replays the task's reference answer",
    "oracle": "searches the symbolic model for a shortest feasible plan that reaches the goal (privileged)",
}
_plugins_loaded = False


def register(name: str, factory: str | Callable, description: str = "") -> None:
    """Register ``factory`` (a callable or ``"module:attr"``) under ``name``."""
    _FACTORIES[name] = factory
    _DESCRIPTIONS[name] = description


def _load_plugins() -> None:
    global _plugins_loaded
    if _plugins_loaded:
        return
    _plugins_loaded = True
    for ep in metadata.entry_points(group="quarc.planners"):
        _FACTORIES.setdefault(ep.name, ep.value)


def names() -> list[str]:
    _load_plugins()
    return sorted(_FACTORIES)


def describe(name: str) -> str:
    return _DESCRIPTIONS.get(name, "")


def create(name: str, **options):
    _load_plugins()
    if name not in _FACTORIES:
        raise UnknownNameError("planner", name, _FACTORIES)
    factory = _FACTORIES[name]
    if isinstance(factory, str):
        mod, _, attr = factory.partition(":")
        factory = getattr(import_module(mod), attr)
    return factory(**options)
