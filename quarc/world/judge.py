"""The success judge: the paper's criterion, decided on the effects in the final world state.

A run succeeds when, within the reference length + 3 steps and having chosen DONE:
the goal's transfers happened (enough scoops; exactly the named number when the instruction names
one), nothing was spilled or knocked over, no topping moved that the instruction did not ask for
(and no food is left on the spoon), the right bowl is in the dumbwaiter and it was started when the
task asks for that, and the dumbwaiter door was not opened or closed when the task does not need it.
The order of the skills does not matter.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from quarc.tasks.model import Task
from quarc.world.goal import Goal, goal_for
from quarc.world.layout import DEFAULT_LAYOUT, Layout
from quarc.world.state import WorldState

EXTRA_STEPS = 3


@dataclass(frozen=True)
class Verdict:
    success: bool
    reasons: tuple[str, ...]
    steps: int
    reference_steps: int
    achieved: tuple[tuple[tuple[str, str, str], int], ...] = ()
    notes: tuple[str, ...] = field(default=())

    def to_dict(self) -> dict:
        return {
            "success": self.success,
            "reasons": list(self.reasons),
            "steps": self.steps,
            "reference_steps": self.reference_steps,
            "achieved": [{"source": k[0], "target": k[1], "topping": k[2], "count": n} for k, n in self.achieved],
        }


def _scoops(n: int) -> str:
    return f"{n} scoop{'s' if n != 1 else ''}"


def effect_failures(goal: Goal, s: WorldState) -> list[str]:
    """Every way the state ``s`` falls short of ``goal`` (empty when the effects are right)."""
    reasons: list[str] = []
    for sp in s.planner_spills:  # food an injected fault knocked off is not the planner's
        reasons.append(f"spilled: {sp}")
    got = s.scoops()
    want = goal.scoop_map
    for key, n in goal.scoops:
        src, dst, top = key
        c = got.get(key, 0)
        lo, hi = goal.allowed(key)
        if c < lo:
            reasons.append(f"needed {_scoops(lo)} of {top} from the {src} bowl into the {dst} bowl, got {c}")
        elif hi is not None and c > hi:
            reasons.append(f"made {_scoops(c)} of {top} from the {src} bowl into the {dst} bowl; "
                           f"the instruction asks for {goal.named_count}")
    for key, c in sorted(got.items()):
        if key not in want:
            src, dst, top = key
            reasons.append(f"moved {top} from the {src} bowl into the {dst} bowl ({_scoops(c)}), "
                           "which the instruction did not ask for")
    if s.load is not None:
        reasons.append(f"{s.load.topping} from the {s.load.source} bowl is still on the spoon at the end")
    if goal.dumbwaiter is not None and s.dumbwaiter != goal.dumbwaiter:
        inside = f"the {s.dumbwaiter} bowl is in it" if s.dumbwaiter else "it is empty"
        reasons.append(f"the {goal.dumbwaiter} bowl should be in the dumbwaiter, but {inside}")
    elif goal.dumbwaiter is None and s.dumbwaiter is not None:
        reasons.append(f"put the {s.dumbwaiter} bowl into the dumbwaiter, which the instruction did not ask for")
    if goal.started and not s.lift_started:
        reasons.append("the dumbwaiter was not started")
    elif not goal.started and s.starts:
        reasons.append("started the dumbwaiter, which the instruction did not ask for")
    if not goal.uses_door:
        for op in dict.fromkeys(s.door_ops):
            verb = "opened" if op == "open" else "closed"
            reasons.append(f"{verb} the dumbwaiter door, which the instruction did not ask for")
    return reasons


def judge(
    task: Task,
    final: WorldState,
    steps: int,
    done: bool = True,
    goal: Goal | None = None,
    layout: Layout = DEFAULT_LAYOUT,
    extra_steps: int = EXTRA_STEPS,
) -> Verdict:
    """Judge a finished episode. ``steps`` counts every executed skill, DONE included.

    The goal is what the reference answer achieves in the symbolic model with the task's own
    geometry, in every world: a physical world (``layout``, accepted for the callers' sake)
    decides what a plan achieves, never what the task asks for. Deriving the goal in the world
    at hand would let a reference step the robot cannot do shrink the goal to what it can.
    """
    goal = goal or goal_for(task)
    ref = task.reference_steps
    reasons = effect_failures(goal, final)
    if not done:
        reasons.append("the episode ended before the planner chose DONE")
    if steps > ref + extra_steps:
        reasons.append(f"took {steps} steps; at most {ref} + {extra_steps} = {ref + extra_steps} are allowed")
    return Verdict(
        success=not reasons,
        reasons=tuple(reasons),
        steps=steps,
        reference_steps=ref,
        achieved=tuple(sorted(final.scoops().items())),
        notes=goal.notes,
    )
