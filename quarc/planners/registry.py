"""Planners by name (:data:`PLANNERS`, entry-point group ``quarc.planners``), and building one for a run.

What a planner takes from a run (``quarc eval``'s ``--temperature``, ``--max-replans``, ...) is
declared by its class (:attr:`quarc.planners.base.Planner.run_settings`, ``needs_model``), so
that the runner never asks which planner it is building.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

from quarc.planners.base import CAPABILITIES, Planner
from quarc.planners.options import check_planner_options
from quarc.registry import Registry

def _check_class(name: str, f) -> str | None:
    """A planner class that is no :class:`Planner` subclass must declare every capability itself
    (a factory function gets the base class's defaults)."""
    if isinstance(f, type) and not issubclass(f, Planner):
        left = [c for c in CAPABILITIES if not hasattr(f, c)]
        if left:
            return (f"does not declare {', '.join(left)} (a planner class subclasses quarc.planners.base.Planner "
                    f"or declares {', '.join(CAPABILITIES)})")
    return None


PLANNERS = Registry("planner", group="quarc.planners", check=_check_class)

for _name, _target, _description in (
    ("reference", "quarc.planners.scripted:ReferencePlanner", "replays the task's reference answer"),
    ("oracle", "quarc.planners.oracle:OraclePlanner",
     "searches the symbolic model for a shortest feasible plan that reaches the goal (privileged)"),
    ("naive-llm", "quarc.planners.llm:NaiveLLMPlanner", "text only, one skill per answer (paper: Naive LLM)"),
    ("naive-mllm", "quarc.planners.llm:NaiveMLLMPlanner", "with the image, one skill per answer (paper: Naive MLLM)"),
    ("cot", "quarc.planners.llm:CoTPlanner", "describe this iteration's goal, then choose (paper: ViLa / CoT)"),
    ("cot-sc", "quarc.planners.llm:CoTSCPlanner",
     "whole remaining sequence, vote against the sequence buffer, discrepancy prompt (paper: CoT+SC)"),
    ("cot-sc-sa", "quarc.planners.llm:CoTSCSAPlanner",
     "cot-sc + skill affordance checks, feedback and bounded replanning (paper's method)"),
    ("cot-sc-sav", "quarc.planners.llm:CoTSCSAVPlanner",
     "cot-sc-sa + verification of each skill's observed effect: repeat or repair within the replan budget"),
    ("sc-sample", "quarc.planners.llm:SCSamplePlanner", "classic self-consistency: k samples per step, majority vote"),
    ("human", "quarc.planners.human:HumanPlanner",
     "a person chooses each skill in the web app, with the affordance check of cot-sc-sa (needs --serve)"),
):
    PLANNERS.register(_name, _target, description=_description)


def register(name: str, factory: str | Callable, description: str = "") -> None:
    """Register ``factory`` (a class or callable, or ``"module:attr"``) under ``name``."""
    PLANNERS.register(name, factory, description=description)


def names() -> list[str]:
    return PLANNERS.names()


def describe(name: str) -> str:
    return PLANNERS.entry(name).description if name in PLANNERS else ""


def factory(name: str) -> Callable:
    return PLANNERS.load(name)


def declared(name: str) -> type[Planner]:
    """The class whose capabilities the planner ``name`` has (``needs_model``, ``needs_person``,
    ``run_settings``, ...): its factory when that is a class (the registry refused it if it does
    not declare them all), else the base class's defaults (a factory function)."""
    f = factory(name)
    return f if isinstance(f, type) else Planner


def needs_model(name: str) -> bool:
    """Whether the planner talks to a model (its class sets ``needs_model``)."""
    return declared(name).needs_model


def needs_person(name: str) -> bool:
    """Whether a person chooses the planner's skills at the web app (its class sets ``needs_person``)."""
    return declared(name).needs_person


def create(name: str, **options):
    """The planner ``name`` with ``options``; an unknown or ill-typed option is a QuarcError
    (:mod:`quarc.planners.options`)."""
    f = factory(name)
    return f(**check_planner_options(name, f, options))


def create_for_run(name: str, settings: Mapping[str, Any], model=None, **explicit):
    """The planner ``name`` with the run ``settings`` its class declares in ``run_settings``, and
    ``model`` when it ``needs_model``. Settings it does not declare are not passed; ``explicit``
    options (asked for by name) always are, so that one it does not take is refused."""
    taken = {k: settings[k] for k in declared(name).run_settings if k in settings}
    if needs_model(name):
        taken["model"] = model
    return create(name, **taken, **explicit)
