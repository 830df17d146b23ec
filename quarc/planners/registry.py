"""Registry of planners by name, with entry-point plugins and "did you mean" on unknown names."""

from __future__ import annotations

from collections.abc import Callable
from importlib import import_module, metadata

from quarc.errors import UnknownNameError

_FACTORIES: dict[str, str | Callable] = {
    "reference": "quarc.planners.scripted:ReferencePlanner",
    "oracle": "quarc.planners.oracle:OraclePlanner",
    "naive-llm": "quarc.planners.llm:NaiveLLMPlanner",
    "naive-mllm": "quarc.planners.llm:NaiveMLLMPlanner",
    "cot": "quarc.planners.llm:CoTPlanner",
    "cot-sc": "quarc.planners.llm:CoTSCPlanner",
    "cot-sc-sa": "quarc.planners.llm:CoTSCSAPlanner",
    "sc-sample": "quarc.planners.llm:SCSamplePlanner",
}
_DESCRIPTIONS: dict[str, str] = {
    "reference": "replays the task's reference answer",
    "oracle": "searches the symbolic model for a shortest feasible plan that reaches the goal (privileged)",
    "naive-llm": "text only, one skill per answer (paper: Naive LLM)",
    "naive-mllm": "with the image, one skill per answer (paper: Naive MLLM)",
    "cot": "describe this iteration's goal, then choose (paper: ViLa / CoT)",
    "cot-sc": "whole remaining sequence, vote against the sequence buffer, discrepancy prompt (paper: CoT+SC)",
    "cot-sc-sa": "cot-sc + skill affordance checks, feedback and bounded replanning (paper's method)",
    "sc-sample": "classic self-consistency: k samples per step, majority vote",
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


def factory(name: str) -> Callable:
    _load_plugins()
    if name not in _FACTORIES:
        raise UnknownNameError("planner", name, _FACTORIES)
    f = _FACTORIES[name]
    if isinstance(f, str):
        mod, _, attr = f.partition(":")
        f = getattr(import_module(mod), attr)
    return f


def needs_model(name: str) -> bool:
    """Whether the planner talks to a model (its class sets ``needs_model``)."""
    return bool(getattr(factory(name), "needs_model", False))


def create(name: str, **options):
    """The planner ``name`` with ``options``; an unknown or ill-typed option is a QuarcError."""
    from quarc.planners.options import check_planner_options

    f = factory(name)
    return f(**check_planner_options(name, f, options))
