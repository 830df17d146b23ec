"""The kind of each reason the judge gives: what two worlds must agree on.

The symbolic world and MuJoCo word a verdict's details differently (how many balls spilled, where
they landed), but a plan must fail in both for the same kinds of reasons. :func:`reason_kind`
names the kind of one reason of :func:`quarc.world.judge.judge` by its fixed opening words.
"""

from __future__ import annotations

_KINDS = (
    ("spilled: ", "spill"),
    ("needed ", "too few scoops"),
    ("made ", "too many scoops"),
    ("moved ", "unasked transfer"),
    ("the episode ended before the planner chose DONE", "no DONE"),
    ("took ", "too many steps"),
    ("started the dumbwaiter, which", "unasked start"),
    ("the dumbwaiter was not started", "not started"),
    ("put the ", "unasked dumbwaiter bowl"),
    ("opened the dumbwaiter door", "unasked door"),
    ("closed the dumbwaiter door", "unasked door"),
    ("planner ", "planner error"),
    ("the episode could not run", "episode error"),
)


def reason_kind(reason: str) -> str:
    """``"spill"``, ``"too few scoops"``, ...; ``"other"`` for a reason the judge does not give."""
    for head, kind in _KINDS:
        if reason.startswith(head):
            return kind
    if reason.endswith("is still on the spoon at the end"):
        return "food on the spoon"
    if " bowl should be in the dumbwaiter, but " in reason:
        return "wrong dumbwaiter bowl"
    return "other"


def verdict_kinds(reasons) -> tuple[bool, tuple[str, ...]]:
    """(success, the sorted set of reason kinds) of a verdict's reasons."""
    reasons = list(reasons)
    return not reasons, tuple(sorted({reason_kind(r) for r in reasons}))
