"""One root exception for the project; the CLI turns each into a clean message.

A planner's bad output is not an exception: it is a recorded task failure with a reason.
These exceptions are for input the project cannot use at all and for misuse of its API.
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable


class QuarcError(Exception):
    """Root of every error quarc raises on purpose."""


class TaskSourceError(QuarcError):
    """A task source (suite name, file or folder) cannot be read at all."""


class TaskFormatError(QuarcError):
    """One task is malformed or inconsistent; the loader records it as invalid and goes on."""


class PlanFileError(QuarcError):
    """A plan file cannot be read."""


class Interrupted(QuarcError):
    """The user stopped a command (Ctrl-C, or a ``kill``); the message says what was kept and how
    to go on. ``exit_code``: 130 for SIGINT, 143 for SIGTERM (the shells' 128 + signal)."""

    def __init__(self, message: str, exit_code: int = 130):
        super().__init__(message)
        self.exit_code = exit_code


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised where Ctrl-C would be, so that a killed run ends like an interrupted one
    (its workers stopped, what finished kept)."""


#: How many known names an "unknown name" message lists (a suite has 150 task ids).
_MAX_KNOWN = 12


class UnknownNameError(QuarcError, KeyError):
    """A name looked up in a registry does not exist; the message suggests close names."""

    def __init__(self, kind: str, name: str, known: Iterable[str]):
        known = sorted(known)
        close = difflib.get_close_matches(name, known, n=3, cutoff=0.5)
        msg = f"unknown {kind} {name!r}"
        if close:
            msg += f"; did you mean {', '.join(repr(c) for c in close)}?"
        shown = known if len(known) <= _MAX_KNOWN else known[:_MAX_KNOWN] + [f"... {len(known)} in all"]
        msg += f" (known: {', '.join(shown) if known else 'none'})"
        super().__init__(msg)
        self.kind, self.name, self.known = kind, name, known

    def __str__(self) -> str:  # KeyError quotes its message otherwise
        return str(self.args[0])
