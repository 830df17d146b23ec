"""Strict input schemas: the base model every file and option schema of quarc derives from.

Every input (task files, suites, plan files, run configurations, planner and backend options,
result rows) is read through a pydantic model derived from :class:`Strict`: unknown keys are
errors with "did you mean", NaN and infinities are refused, and a failed validation becomes one
line a person can act on (:func:`one_line`), never a traceback.

``Strict`` is for files (JSON/YAML types must match: ``"false"`` is not a boolean, ``"1400"``
not a number); :class:`Lenient` is for values typed on a command line, where ``true``/``false``
and numbers arrive as text and are converted by the field's type (``vision=maybe`` is still
refused).
"""

from __future__ import annotations

import difflib
import re
from typing import Any, ClassVar

from pydantic import BaseModel, ConfigDict, ValidationError, model_validator
from pydantic_core import PydanticCustomError


def did_you_mean(word: str, known) -> str:
    """``"; did you mean 'x'?"`` for the closest known names, or ``""``."""
    close = difflib.get_close_matches(str(word), sorted(known), n=2, cutoff=0.6)
    return f"; did you mean {' or '.join(repr(c) for c in close)}?" if close else ""


def unknown_key_message(key, known, noun: str = "key") -> str:
    return f"unknown {noun} {key!r}{did_you_mean(key, known)} (known: {', '.join(sorted(known)) or 'none'})"


class Strict(BaseModel):
    """Base of the file schemas: unknown keys refused with "did you mean", no type coercion."""

    model_config = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False, frozen=True,
                              hide_input_in_errors=False)
    #: what a key of this schema is called in messages ("key", "option", ...)
    noun: ClassVar[str] = "key"

    @model_validator(mode="before")
    @classmethod
    def _known_keys(cls, data: Any) -> Any:
        if isinstance(data, dict):
            known = set(cls.model_fields) | {f.alias for f in cls.model_fields.values() if f.alias}
            for key in data:
                if key not in known:
                    raise PydanticCustomError("unknown_key", "{message}",
                                              {"message": unknown_key_message(key, known, cls.noun)})
        return data


class Lenient(Strict):
    """Base of the option schemas filled from command-line text: values are converted by type."""

    model_config = ConfigDict(extra="forbid", strict=False, allow_inf_nan=False, frozen=True)


def _loc(loc) -> str:
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        elif "[" in str(part):  # pydantic's names for validator and union branches (no field name has one)
            continue  # pydantic's names for validator branches mean nothing to a reader
        else:
            out += ("." if out else "") + str(part)
    return out


def _short(value, n: int = 60) -> str:
    text = repr(value)
    return text if len(text) <= n else text[: n - 3] + "..."


def one_line(err: ValidationError, where: str = "", echo: bool = True) -> str:
    """The errors of ``err`` as one line: ``where: path.to.field: message (got value)``; with
    ``echo=False`` only the value's type is named (options that may hold a credential)."""
    parts = []
    seen = set()
    for e in err.errors(include_url=False):
        loc = _loc(e["loc"])
        msg = e["msg"]
        if e["type"] not in ("unknown_key", "value_error", "missing", "assertion_error") and "input" in e:
            msg += f" (got {_short(e['input'])})" if echo else f" (got a value of type {type(e['input']).__name__})"
        if e["type"] == "literal_error" and isinstance(e.get("input"), str):  # "hgh" -> did you mean 'high'
            known = re.findall(r"'([^']*)'", str((e.get("ctx") or {}).get("expected", "")))
            msg += did_you_mean(e["input"].lower(), known) or did_you_mean(e["input"], known)
        if e["type"] == "value_error" and msg.startswith("Value error, "):
            msg = msg[len("Value error, "):]
        text = f"{loc}: {msg}" if loc else msg
        if text not in seen:
            seen.add(text)
            parts.append(text)
    body = "; ".join(parts[:3]) + (f"; and {len(parts) - 3} more" if len(parts) > 3 else "")
    return f"{where}: {body}" if where else body
