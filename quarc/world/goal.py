"""What a task asks for, derived from the effects of its reference answer.

The goal is not the reference's sequence of skills but what it achieves: which toppings went from
which bowl into which bowl and how many scoops, which bowl ended in the dumbwaiter, and whether
the dumbwaiter was started. The instruction decides how strictly the number of scoops is read:
when it names a number ("two scoops", "in one scoop", "once") the count must match; when it
leaves the amount open ("some beans") more scoops than the reference are fine.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from quarc.tasks.model import Task
from quarc.tasks.skills import DONE
from quarc.world.dynamics import apply
from quarc.world.layout import DEFAULT_LAYOUT, Layout
from quarc.world.state import WorldState, initial_state

_NUM = {"a": 1, "an": 1, "one": 1, "single": 1, "two": 2, "three": 3, "four": 4, "five": 5,
        "six": 6, "1": 1, "2": 2, "3": 3, "4": 4, "5": 5, "6": 6, "a couple of": 2, "a pair of": 2}
_SCOOPS = re.compile(
    r"\b(a couple of|a pair of|an|a|one|single|two|three|four|five|six|[1-6])\s+"
    r"(?:single\s+|big\s+|small\s+|full\s+|heaping\s+|generous\s+|level\s+|more\s+)?(?:spoonfuls?|scoops?)\b",
    re.IGNORECASE,
)
_TIMES = re.compile(r"\b(once|twice|thrice|(two|three|four) times)\b", re.IGNORECASE)
_TIMES_N = {"once": 1, "twice": 2, "thrice": 3, "two times": 2, "three times": 3, "four times": 4}


def named_scoops(instruction: str) -> int | None:
    """The number of scoops an instruction names, or None when it leaves the amount open."""
    m = _SCOOPS.search(instruction)
    if m:
        return _NUM[m.group(1).lower()]
    m = _TIMES.search(instruction)
    if m:
        return _TIMES_N[m.group(1).lower()]
    return None


Key = tuple[str, str, str]  # (source colour, target colour, topping)


@dataclass(frozen=True)
class Goal:
    scoops: tuple[tuple[Key, int], ...]  # what the reference delivers
    named_count: int | None  # what the instruction names, None when open
    dumbwaiter: str | None  # the bowl that must end in the dumbwaiter
    started: bool  # whether the dumbwaiter must be started
    uses_door: bool  # whether the task needs the dumbwaiter at all
    reference_state: WorldState
    notes: tuple[str, ...] = ()

    @property
    def scoop_map(self) -> dict[Key, int]:
        return dict(self.scoops)

    def allowed(self, key: Key) -> tuple[int, int | None]:
        """(min, max) scoops accepted for ``key``; max None means no upper bound."""
        ref = self.scoop_map.get(key, 0)
        if self.named_count is None:
            return ref, None
        if len(self.scoops) == 1 and self.named_count != ref:
            # the instruction and the reference disagree; either reading is accepted
            return min(ref, self.named_count), max(ref, self.named_count)
        return ref, ref

    def to_dict(self) -> dict:
        return {
            "scoops": [{"source": k[0], "target": k[1], "topping": k[2], "count": n} for k, n in self.scoops],
            "named_count": self.named_count, "dumbwaiter": self.dumbwaiter, "started": self.started,
            "uses_door": self.uses_door, "notes": list(self.notes),
        }


def goal_for(task: Task, layout: Layout = DEFAULT_LAYOUT) -> Goal:
    """Replay the task's reference answer in the symbolic model and read off its effects."""
    s = initial_state(task)
    notes: list[str] = []
    for i, skill in enumerate(task.answer, 1):
        if skill == DONE:
            break
        s, o = apply(s, skill, layout)
        if not o.feasible:
            notes.append(f"reference step {i} {skill}: {o.affordance.feedback}")
    if s.spills:
        notes.append("the reference answer itself spills: " + "; ".join(map(str, s.spills)))
    scoops = tuple(sorted(s.scoops().items()))
    named = named_scoops(task.instruction)
    if named is not None and len(scoops) == 1 and scoops[0][1] != named:
        notes.append(f"the instruction names {named} scoop(s) but the reference answer makes {scoops[0][1]}; both are accepted")
    return Goal(
        scoops=scoops,
        named_count=named,
        dumbwaiter=s.dumbwaiter,
        started=s.lift_started,
        uses_door=bool(s.door_ops) or s.dumbwaiter is not None,
        reference_state=s,
        notes=tuple(notes),
    )
