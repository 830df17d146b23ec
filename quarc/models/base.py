"""The model interface the planners talk to; every backend implements it.

A planner builds a list of :class:`Message` (text plus optional PNG images) and calls
``model.complete(messages, params)``. Backends raise :class:`ModelError` subclasses after their
own retries; planners record such an error as the episode's failure and the run goes on.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

from quarc.errors import QuarcError


class ModelError(QuarcError):
    """A model call failed (after any retries)."""


class ModelUnavailable(ModelError):
    """The server cannot be reached, the key is missing, or the runtime is not installed."""


class ModelResponseError(ModelError):
    """The server answered, but with an error status or a body that is not a completion."""


@dataclass(frozen=True)
class Message:
    role: str  # "system" | "user" | "assistant"
    text: str
    images: tuple[bytes, ...] = ()  # PNG bytes, in order after the text


def fold_system(messages: list[Message]) -> list[Message]:
    """System messages prepended to the first user message (for chat templates without a system role).

    The system text comes first and unchanged, so consecutive requests share a prefix that a
    server's prompt cache can reuse.
    """
    system = "\n\n".join(m.text for m in messages if m.role == "system")
    rest = [m for m in messages if m.role != "system"]
    if not system:
        return rest
    for i, m in enumerate(rest):
        if m.role == "user":
            rest[i] = Message("user", system + "\n\n" + m.text, m.images)
            return rest
    return [Message("user", system)] + rest


@dataclass(frozen=True)
class GenerationParams:
    temperature: float = 0.0
    max_tokens: int = 512
    seed: int | None = None
    stop: tuple[str, ...] = ()
    #: Constrain the answer's form: None, a GBNF grammar (llama.cpp) or a JSON schema (dict),
    #: under the key "grammar" or "json_schema". Backends without support ignore it and say so.
    constraint: dict | None = None


@dataclass(frozen=True)
class Capabilities:
    vision: bool = False
    max_context: int = 8192
    structured_output: bool = False


@dataclass
class Completion:
    text: str
    model: str
    prompt_tokens: int = 0
    completion_tokens: int = 0
    latency_s: float = 0.0
    cached: bool = False
    cost_usd: float | None = None
    images_dropped: int = 0  # images the backend could not take (text-only model)
    retries: int = 0
    meta: dict = field(default_factory=dict)

    @property
    def tokens(self) -> int:
        return self.prompt_tokens + self.completion_tokens


@runtime_checkable
class Model(Protocol):
    name: str
    capabilities: Capabilities

    def complete(self, messages: list[Message], params: GenerationParams = GenerationParams()) -> Completion:
        ...
