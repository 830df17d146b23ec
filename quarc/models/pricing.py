"""The cost of a call from a small, editable price table (``prices.json`` beside this module).

``QUARC_PRICES=/path/to/prices.json`` replaces the built-in table (same format). A model is
found by its exact name, else by the longest listed name it extends with ``-``
(``gpt-4o-mini-2024-07-18`` -> ``gpt-4o-mini``). A model that is not listed costs ``None``:
unknown, never a guess.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from functools import lru_cache
from importlib import resources
from pathlib import Path

from quarc.errors import QuarcError

ENV = "QUARC_PRICES"


@dataclass(frozen=True)
class Price:
    """USD per million tokens."""

    input: float
    output: float
    cached_input: float | None = None


class PriceTable:
    def __init__(self, prices: dict[str, Price], source: str = "", checked: str = ""):
        self.prices = dict(prices)
        self.source = source
        self.checked = checked

    @classmethod
    def from_dict(cls, data: dict, source: str = "") -> "PriceTable":
        models = data.get("models", data)
        prices = {}
        for name, p in models.items():
            if name.startswith("_"):
                continue
            try:
                prices[name] = Price(float(p["input"]), float(p["output"]),
                                     None if p.get("cached_input") is None else float(p["cached_input"]))
            except (KeyError, TypeError, ValueError) as e:
                raise QuarcError(f"price table {source or '(dict)'}: entry {name!r} needs numeric 'input' and "
                                 f"'output' (USD per million tokens): {e}") from None
        return cls(prices, source, str(data.get("_checked", "")))

    @classmethod
    def load(cls, path: str | Path | None = None) -> "PriceTable":
        if path is None:
            text = resources.files("quarc.models").joinpath("prices.json").read_text("utf-8")
            source = "built-in prices.json"
        else:
            try:
                text = Path(path).read_text("utf-8")
            except OSError as e:
                raise QuarcError(f"cannot read the price table {path}: {e}") from None
            source = str(path)
        try:
            data = json.loads(text)
        except json.JSONDecodeError as e:
            raise QuarcError(f"price table {source} is not valid JSON: {e}") from None
        return cls.from_dict(data, source)

    def lookup(self, model: str) -> Price | None:
        if model in self.prices:
            return self.prices[model]
        best = None
        for name in self.prices:
            if model.startswith(name + "-") and (best is None or len(name) > len(best)):
                best = name
        return self.prices[best] if best else None

    def cost(self, model: str, prompt_tokens: int, completion_tokens: int, cached_tokens: int = 0) -> float | None:
        """USD for one call, or None when ``model`` is not in the table."""
        p = self.lookup(model)
        if p is None:
            return None
        cached = min(max(cached_tokens, 0), prompt_tokens) if p.cached_input is not None else 0
        usd = ((prompt_tokens - cached) * p.input + cached * (p.cached_input or 0.0)
               + completion_tokens * p.output) / 1_000_000
        return round(usd, 8)


@lru_cache(maxsize=8)
def _table_for(path: str | None) -> PriceTable:
    return PriceTable.load(path)


def price_table() -> PriceTable:
    """The table in effect: ``$QUARC_PRICES`` when set, else the built-in one."""
    return _table_for(os.environ.get(ENV) or None)


def cost(model: str, prompt_tokens: int, completion_tokens: int, cached_tokens: int = 0) -> float | None:
    return price_table().cost(model, prompt_tokens, completion_tokens, cached_tokens)
