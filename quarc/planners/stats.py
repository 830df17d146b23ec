"""What choosing a step cost and what happened while choosing it, as typed values.

A planner returns a :class:`StepStats` with each :class:`~quarc.planners.base.Decision` (none:
zeros); the episode keeps one per step and :class:`EpisodeStats` adds them up; the result rows and
the summaries read nothing else (not the planners' traces, which stay what the web app and the
report show). A misspelt field is a ``TypeError`` where the planner builds it, a value of the wrong
type a ``TypeError`` or ``ValueError`` there too: no statistic silently becomes 0.

The cost rule, once (:func:`total_cost`): a total is unknown (None) as soon as one of its parts
made a model call whose price is unknown; a part without a call costs nothing.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass


def _count(owner: str, name: str, v) -> None:
    if isinstance(v, bool) or not isinstance(v, int):
        raise TypeError(f"{owner}.{name} is a count (int), not {type(v).__name__}")
    if v < 0:
        raise ValueError(f"{owner}.{name} is a count, not {v}")


@dataclass(frozen=True)
class CallStats:
    """One model call: its tokens, its price (None: unknown), whether the cache answered it, and
    the images the backend could not take."""

    prompt_tokens: int = 0
    completion_tokens: int = 0
    cost_usd: float | None = None
    cached: bool = False
    images_dropped: int = 0

    def __post_init__(self):
        for name in ("prompt_tokens", "completion_tokens", "images_dropped"):
            _count("CallStats", name, getattr(self, name))
        if self.cost_usd is not None and (isinstance(self.cost_usd, bool) or not isinstance(self.cost_usd, (int, float))
                                          or self.cost_usd < 0):
            raise TypeError(f"CallStats.cost_usd is a price in USD (>= 0) or None, not {self.cost_usd!r}")
        if not isinstance(self.cached, bool):
            raise TypeError(f"CallStats.cached is a bool, not {type(self.cached).__name__}")

    @classmethod
    def of(cls, completion) -> CallStats:
        """The statistics of a :class:`quarc.models.base.Completion`."""
        return cls(completion.prompt_tokens, completion.completion_tokens, completion.cost_usd, completion.cached,
                   completion.images_dropped)

    @property
    def tokens(self) -> int:
        return self.prompt_tokens + self.completion_tokens


@dataclass(frozen=True)
class StepStats:
    """One step's decision: its model ``calls`` (in the order they were made), whether the vote
    and the sequence buffer disagreed (``discrepancy``: the discrepancy prompt was asked), and the
    ``replans`` after the affordance check refused a choice."""

    calls: tuple[CallStats, ...] = ()
    discrepancy: bool = False
    replans: int = 0

    def __post_init__(self):
        if not isinstance(self.calls, tuple) or not all(isinstance(c, CallStats) for c in self.calls):
            raise TypeError("StepStats.calls is a tuple of CallStats")
        if not isinstance(self.discrepancy, bool):
            raise TypeError(f"StepStats.discrepancy is a bool, not {type(self.discrepancy).__name__}")
        _count("StepStats", "replans", self.replans)


def total_cost(parts: Iterable[tuple[float | None, int]]) -> float | None:
    """The cost of ``parts``, each ``(cost_usd, model_calls)`` (calls, episodes, runs): None when
    a part with a model call has no known cost, else the sum rounded to 6 decimals (a part
    without a call counts 0, whatever its cost says)."""
    parts = list(parts)
    if any(c is None and n for c, n in parts):
        return None
    return round(sum(c or 0.0 for c, _ in parts), 6)


@dataclass(frozen=True)
class EpisodeStats:
    """The statistics of an episode's steps, added up: what its result row records."""

    model_calls: int = 0
    prompt_tokens: int = 0
    completion_tokens: int = 0
    cost_usd: float | None = 0
    cached_calls: int = 0
    images_dropped: int = 0
    discrepancies: int = 0  # steps with a discrepancy
    replans: int = 0

    @classmethod
    def of(cls, steps: Iterable[StepStats]) -> EpisodeStats:
        steps = list(steps)
        calls = [c for s in steps for c in s.calls]
        return cls(model_calls=len(calls), prompt_tokens=sum(c.prompt_tokens for c in calls),
                   completion_tokens=sum(c.completion_tokens for c in calls),
                   cost_usd=total_cost((c.cost_usd, 1) for c in calls),
                   cached_calls=sum(1 for c in calls if c.cached), images_dropped=sum(c.images_dropped for c in calls),
                   discrepancies=sum(1 for s in steps if s.discrepancy), replans=sum(s.replans for s in steps))

    @property
    def tokens(self) -> int:
        return self.prompt_tokens + self.completion_tokens

    def calls_per_step(self, steps: int) -> float:
        return round(self.model_calls / max(steps, 1), 3)

