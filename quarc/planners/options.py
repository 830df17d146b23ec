"""The options each planner takes, as typed schemas: a misspelt or meaningless option is an
error with "did you mean", never silently dropped (``max_replans`` given to ``cot`` does
nothing, so it is refused).

A planner class names its schema in ``option_schema``; :func:`check_planner_options` validates the
keyword arguments of :func:`quarc.planners.registry.create` against it. A plugin planner without
a schema is checked against its constructor's signature.
"""

from __future__ import annotations

import inspect
from pathlib import Path
from typing import Annotated, Any, ClassVar, Literal

from pydantic import ConfigDict, Field, ValidationError

from quarc.errors import QuarcError
from quarc.strict import Strict, one_line, unknown_key_message
from quarc.world.judge import EXTRA_STEPS


#: The planners' defaults, each written here once: the option schemas below, the planner classes
#: (:mod:`quarc.planners.llm`) and the run configuration (:class:`quarc.eval.runconfig.EvalConfig`)
#: take them from here.
TEMPERATURE = 0.0  # greedy answers (the paper's)
SAMPLE_TEMPERATURE = 0.7  # sc-sample's own: its samples must differ
MAX_REPLANS = 5  # cot-sc-sa's replans per step (the paper's)
SAMPLES = 5  # sc-sample's answers per step
PARSE_RETRIES = 1
CONSTRAIN = False  # grammar-constrained answers (the run turns them on for the embedded model)


class _Options(Strict):
    model_config = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False, frozen=True,
                              arbitrary_types_allowed=True)
    noun: ClassVar[str] = "option"


class ModelPlannerOptions(_Options):
    model: Any = None  # an object with ``complete(messages, params)``
    prompt_dir: str | Path | None = None
    temperature: Annotated[float, Field(ge=0.0, le=2.0)] = TEMPERATURE
    max_tokens: Annotated[int, Field(ge=1)] | None = None
    parse_retries: Annotated[int, Field(ge=0, le=10)] = PARSE_RETRIES
    constrain: bool = CONSTRAIN
    knowledge: bool | None = None  # tell the suite's scene facts (None: the planner's default)


class CoTSCSAOptions(ModelPlannerOptions):
    max_replans: Annotated[int, Field(ge=0, le=100)] = MAX_REPLANS
    on_replan_exhausted: Literal["stop", "execute"] = "stop"


class SCSampleOptions(ModelPlannerOptions):
    samples: Annotated[int, Field(ge=1, le=100)] = SAMPLES
    temperature: Annotated[float, Field(ge=0.0, le=2.0)] = SAMPLE_TEMPERATURE


class OracleOptions(_Options):
    layout: Any = None  # a quarc.world.layout.Layout
    extra_steps: Annotated[int, Field(ge=0)] = EXTRA_STEPS


class ScriptedOptions(_Options):
    plan: list[str] | tuple[str, ...] = ()


class NoOptions(_Options):
    pass


def check_planner_options(name: str, factory, options: dict) -> dict:
    """``options`` validated for the planner ``name`` (built by ``factory``); QuarcError when not."""
    schema = getattr(factory, "option_schema", None)
    if isinstance(schema, type) and issubclass(schema, _Options):
        try:
            schema.model_validate(options)
        except ValidationError as e:
            raise QuarcError(one_line(e, f"planner {name!r}")) from None
        return options
    try:
        sig = inspect.signature(factory)
    except (TypeError, ValueError):
        return options
    params = sig.parameters.values()
    if any(p.kind is p.VAR_KEYWORD for p in params):
        return options
    known = {p.name for p in params if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)}
    for k in options:
        if k not in known:
            raise QuarcError(f"planner {name!r}: {unknown_key_message(k, known, 'option')}")
    return options
