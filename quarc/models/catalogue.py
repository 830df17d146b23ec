"""What is known of models by name: capabilities (vision, context, structured output) and chat
template quirks, for the backends to start from. No backend is imported here."""

from __future__ import annotations

import fnmatch
from dataclasses import dataclass

from quarc.models.base import Capabilities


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
