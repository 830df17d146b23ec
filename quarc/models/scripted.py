"""A model that answers from a script: for tests, and to drive planners without a model."""

from __future__ import annotations

from collections.abc import Callable, Sequence

from quarc.models.base import Capabilities, Completion, GenerationParams, Message, ModelResponseError
from quarc.models.options import check_backend_options


class ScriptedModel:
    """Answers with ``answers`` in order (or ``answers(messages, params)`` when callable).

    Records every request in ``calls``. When the script runs out it raises
    :class:`ModelResponseError`, so a test sees an unexpected extra call.
    """

    def __init__(self, answers: Sequence[str] | Callable[[list[Message], GenerationParams], str],
                 name: str = "scripted", vision: bool = True):
        self.name = name
        self.capabilities = Capabilities(vision=vision, max_context=1_000_000, structured_output=False)
        self._answers = answers if callable(answers) else list(answers)
        self.calls: list[tuple[list[Message], GenerationParams]] = []

    def complete(self, messages: list[Message], params: GenerationParams = GenerationParams()) -> Completion:
        self.calls.append((list(messages), params))
        if callable(self._answers):
            text = self._answers(messages, params)
        else:
            if not self._answers:
                raise ModelResponseError(f"scripted model {self.name!r} has no answer left (call {len(self.calls)})")
            text = self._answers.pop(0)
        dropped = 0 if self.capabilities.vision else sum(len(m.images) for m in messages)
        n_in = sum(len(m.text.split()) for m in messages)
        return Completion(text=text, model=self.name, prompt_tokens=n_in, completion_tokens=len(text.split()),
                          images_dropped=dropped)


def make(arg: str | None = None, **options) -> ScriptedModel:
    """The ``scripted`` backend: ``scripted:a|b|c`` answers a, then b, then c (or ``answers=``)."""
    options = check_backend_options("scripted", options)
    answers = options.pop("answers", None)
    if answers is None:
        answers = (arg or "").split("|") if arg else []
    return ScriptedModel(answers, **options)
