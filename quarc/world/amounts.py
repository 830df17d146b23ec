"""Do an instruction's amount words, its reference answer and its step budget agree?

The judge allows the reference's length + 3 steps, and one more scoop takes at least
:data:`SCOOP_COST` steps (move to the source, scoop, move to the target, drop): so the budget
fits exactly the reference's number of scoops, never one more. An instruction must therefore not
admit a reading that asks for more scoops than its reference makes: "a few spoonfuls" (two or
more) with a one-scoop reference, or "as many as you can" with no limit of scoops, would fail a
planner that reads the words as a person does. :func:`fewest_scoops` is the smallest number of
scoops the words admit; :func:`budget_problem` says when the budget cannot fit it.

The built-in suite is checked when it is generated (:mod:`quarc.suites.generator`) and both task
sources by the tests; ``quarc tasks show`` prints the problem as a note for any task file.
"""

from __future__ import annotations

import re

from quarc.world.goal import _NUM, _SCOOPS, _TIMES, goal_for, named_scoops
from quarc.world.judge import EXTRA_STEPS

#: The fewest steps one more scoop takes: move to the source, scoop, move to the target, drop.
SCOOP_COST = 4

_UNIT = r"(?:spoonfuls|spoonsful|scoops|scoopfuls|ladlefuls)"
#: More than one scoop without a number: "a few spoonfuls", "several scoops", "scoops of".
_PLURAL = re.compile(
    r"\b(?:(a\s+few|few|several|some|a\s+number\s+of|lots\s+of|a\s+lot\s+of|plenty\s+of|many|multiple|"
    r"a\s+handful\s+of|a\s+bunch\s+of|more\s+than\s+one|numerous)\s+(?:\w+\s+)?)?" + _UNIT + r"\b",
    re.IGNORECASE)
#: No limit at all: "as many as you can", "as much as possible", "all the beans", "fill".
_UNBOUNDED = re.compile(
    r"\b(as\s+(?:many|much)\b.{0,60}?\bas\s+(?:you\s+can|possible)|all\s+(?:of\s+)?the\b|every\s+(?:bit|one)\b|"
    r"\bfill\b|\bempty\s+the\b)", re.IGNORECASE)


def fewest_scoops(instruction: str) -> tuple[int | None, str]:
    """The fewest scoops the amount words admit (None: no bound, "as many as you can") and the
    words that decide it."""
    n = named_scoops(instruction)
    if n is not None:
        m = _SCOOPS.search(instruction) or _TIMES.search(instruction)
        return n, m.group(0)
    m = _UNBOUNDED.search(instruction)
    if m:
        return None, m.group(0)
    m = _PLURAL.search(instruction)
    if m:
        return 2, m.group(0)
    return 1, "an open amount"


def order_scoops(instruction: str, topping: str) -> tuple[int, str] | None:
    """The count an instruction of several orders names for ``topping`` ("two scoops of taro
    balls and one scoop of mung beans": 2 for taro balls), or None when it names none for it."""
    m = re.search(r"\b(a|an|one|single|two|three|four|five|six|[1-6])\s+(?:spoonfuls?|scoops?)\s+of\s+"
                  r"(?:the\s+)?" + re.escape(topping) + r"\b", instruction, re.IGNORECASE)
    return (_NUM[m.group(1).lower()], m.group(0)) if m else None


def budget_problem(task, extra_steps: int = EXTRA_STEPS) -> str | None:
    """Why ``task``'s instruction admits a reading its step budget cannot fit, or None. An
    instruction of several orders is read per order where it names a count for the order's
    topping ("two scoops of taro balls and one scoop of mung beans")."""
    goal = goal_for(task)
    if not goal.scoops:
        return None
    first = fewest_scoops(task.instruction)
    room = extra_steps // SCOOP_COST  # scoops beyond the reference's that the budget fits
    for (src, dst, top), made in goal.scoops:
        own = order_scoops(task.instruction, top) if len(goal.scoops) > 1 else None
        need, words = own or first
        if need is None:
            return (f"the instruction asks for {words!r} of {top}, which no number of scoops bounds, but the judge "
                    f"allows the reference's {made} scoop(s) + {extra_steps} steps; name the number of scoops")
        if need > made + room:
            return (f"the instruction's {words!r} reads as at least {need} scoops of {top}, but the reference makes "
                    f"{made} and the budget (reference + {extra_steps} steps; one scoop takes {SCOOP_COST}) fits "
                    f"no more")
    return None
