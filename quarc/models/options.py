"""The options each model backend takes, as typed schemas (``--model-option KEY=VALUE`` and the
keyword arguments of :func:`quarc.models.create`).

An option a backend does not know (``vison=false``) is an error with "did you mean", and a value
of the wrong type (``vision=maybe``, ``timeout=-1``, ``max_retries=lots``) is refused instead of
being read as something else. Values typed on the command line arrive as text or as what
:func:`quarc.apps.models_commands._value` made of it, so these schemas convert by type
(``vision=false`` is the boolean false) but do not guess.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any, ClassVar, Literal

from pydantic import ConfigDict, Field, ValidationError

from quarc.errors import QuarcError
from quarc.strict import Lenient, one_line

PositiveSeconds = Annotated[float, Field(gt=0)]


class _Options(Lenient):
    model_config = ConfigDict(extra="forbid", strict=False, allow_inf_nan=False, frozen=True,
                              arbitrary_types_allowed=True)
    noun: ClassVar[str] = "option"


class OpenAIOptions(_Options):
    base_url: str | None = None
    api_key: Any = None  # a str or a quarc.models.secrets.Secret; never from the command line
    timeout: PositiveSeconds = 120.0
    max_retries: Annotated[int, Field(ge=0, le=20)] = 4
    backoff: Annotated[float, Field(ge=0)] = 0.5
    max_backoff: Annotated[float, Field(ge=0)] = 30.0
    vision: bool | None = None
    max_context: Annotated[int, Field(ge=256)] | None = None
    structured_output: bool | None = None
    system_role: bool | None = None
    grammar_field: str | None = "auto"
    json_schema_style: Literal["openai", "llama.cpp"] = "openai"
    image_detail: Literal["low", "high", "auto"] | None = None
    max_tokens_field: str | None = None
    extra_body: dict[str, Any] | None = None
    organization: str | None = None
    key_env: Annotated[str, Field(min_length=1)] = "OPENAI_API_KEY"
    rpm: Annotated[int, Field(ge=1)] | None = None  # requests per minute, shared by the process's requests
    tpm: Annotated[int, Field(ge=1)] | None = None  # tokens per minute, likewise
    pause_file: str | None = None  # set by the runner: the run's processes share 429 pauses through it
    sleep: Any = None  # tests: a replacement for time.sleep
    rng: Any = None  # tests: the backoff's random source


class LocalOptions(_Options):
    model_path: str | Path | None = None
    n_ctx: Annotated[int, Field(ge=256, le=1_048_576)] = 8192
    n_threads: Annotated[int, Field(ge=1, le=1024)] | None = None
    seed: int = 0
    prefix_cache: bool = True
    fast_grammar: bool = True
    name: str | None = None


class ReplayOptions(_Options):
    model: str | None = None
    vision: bool = True
    name: str | None = None


class ScriptedOptions(_Options):
    answers: Any = None
    name: str = "scripted"
    vision: bool = True


SCHEMAS: dict[str, type[_Options]] = {"openai": OpenAIOptions, "local": LocalOptions, "replay": ReplayOptions,
                                      "scripted": ScriptedOptions}


def check_backend_options(backend: str, options: dict) -> dict:
    """``options`` checked for ``backend``; the given keys only, with their values converted by type."""
    schema = SCHEMAS[backend]
    try:
        m = schema.model_validate(options)
    except ValidationError as e:
        raise QuarcError(one_line(e, f"model backend {backend!r}", echo=False)) from None  # a value may be a key
    return {k: getattr(m, k) for k in options}
