"""Execution faults: seeded mishaps of skills that would otherwise have worked.

A real robot misses scoops, spills part of a drop, stops a pull short and lets a spoon slip.
``quarc eval --faults NAME[=P] ...`` makes these part of an episode. Each fault belongs to one
skill and strikes, with probability ``P`` per chance, a *feasible* execution of that skill that
would go as intended (course ``do``): it replaces that course by the fault's own course, which
the skill's spec (:mod:`quarc.world.specs`) gives a symbolic effect and the skill's module
(:mod:`quarc.skills`) carries out in MuJoCo. A fault strikes at most once per episode, and the
step budget of the episode grows by the steps its recovery takes (:attr:`Fault.recovery_steps`),
so that a task stays solvable by recovering: scoop again, pull again, grasp again. A fault that
turns out to find nothing to act on (:meth:`FaultPlan.withdraw`: a short scoop of a spoonful of
one ball, which keeps its ball) does not strike: the execution goes as intended and is not
recorded as faulted.

Whether a fault strikes is drawn from the run seed, the task id, the step and the fault's name
(:func:`draw`), never from a world's own random state: the same seed gives the same faults in
the symbolic world and in MuJoCo. Food a fault knocks off lands on the table as a spill whose
cause starts with :data:`~quarc.world.state.INJECTED`; the judge does not count it as the
planner's spill.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass, field

from quarc.errors import QuarcError
from quarc.strict import did_you_mean
from quarc.tasks import skills as S
from quarc.tasks.model import TOFU
from quarc.world.specs.base import DO, Course, Situation

# the courses the faults give (each spec lists its own in ``ways``)
SHORT_SCOOP = "short scoop"
EMPTY_SCOOP = "empty scoop"
PART_MISS = "partial miss"
SHORT_PULL = "short pull"
SLIP = "slip"


@dataclass(frozen=True)
class Fault:
    name: str
    skill: str  # the skill kind it strikes
    way: str  # the course it gives
    meaning: str
    recovery: str  # what the planner does about it
    recovery_steps: int  # steps the recovery takes at least; the episode's budget grows by them
    default: float = 0.3  # probability per chance when given without =P


FAULTS: dict[str, Fault] = {f.name: f for f in (
    Fault("scoop-short", S.SCOOP, SHORT_SCOOP,
          "the spoon comes up with about half a spoonful; the rest falls back into the bowl",
          "nothing needed: the scoop still counts (a smaller one)", 0),
    Fault("scoop-empty", S.SCOOP, EMPTY_SCOOP,
          "the spoon comes up empty: everything falls back into the bowl (tofu pudding too)",
          "scoop again", 1),
    Fault("drop-miss", S.DROP_FOOD, PART_MISS,
          "about half of the balls on the spoon miss the bowl and land on the table beside it "
          "(an injected fault, not the planner's spill; the rest is delivered)",
          "nothing needed: the drop still counts", 0),
    Fault("pull-short", S.PULL_BOWL_CLOSER, SHORT_PULL,
          "the pull stops partway to the staging spot, on a free place of the table; the hand stays at the bowl",
          "pull again", 1),
    Fault("grasp-slip", S.GRASP_SPOON, SLIP,
          "the spoon slips out of the closing gripper and stays in the tool holder; the gripper is empty",
          "grasp again", 1),
)}


def parse_rates(items, registry: dict, what: str) -> dict[str, float]:
    """``["scoop-empty", "drop-miss=0.5"]`` -> ``{"drop-miss": 0.5, "scoop-empty": <default>}``;
    :class:`QuarcError` with one line for an unknown name, a name given twice or a bad P."""
    out: dict[str, float] = {}
    for item in items or ():
        name, eq, p = str(item).partition("=")
        name = name.strip()
        if name not in registry:
            raise QuarcError(f"unknown {what} {name!r}{did_you_mean(name, list(registry))} "
                             f"(known: {', '.join(registry)})")
        if name in out:
            raise QuarcError(f"{what} {name!r} is given twice")
        if eq:
            try:
                v = float(p)
            except ValueError:
                raise QuarcError(f"{what} {name}={p}: P must be a number from 0 to 1") from None
            if not (0.0 <= v <= 1.0) or math.isnan(v):
                raise QuarcError(f"{what} {name}={p}: P must be from 0 to 1")
        else:
            v = registry[name].default
        out[name] = v
    return dict(sorted(out.items()))


def parse_faults(items) -> dict[str, float]:
    return parse_rates(items, FAULTS, "fault")


def draw(seed: int, task_id: str, step: int, name: str) -> float:
    """A uniform number in [0, 1) from (seed, task, step, name): the same in every world."""
    h = hashlib.sha256(f"{seed}|{task_id}|{step}|{name}".encode()).digest()
    return int.from_bytes(h[:8], "big") / 2.0 ** 64


# --- where a fault can strike -------------------------------------------------------------------
SHORT_PULL_FRACTIONS = (0.5, 0.4, 0.6, 0.3, 0.7)  # how far along its way a short pull stops, first that is free
CLEAR = 0.03  # at least this much between the rims of the stopped bowl and any other bowl


def short_pull_point(sit: Situation) -> tuple[float, float] | None:
    """Where a short pull of the bowl at hand stops: the first point along its way to the staging
    spot (:data:`SHORT_PULL_FRACTIONS`) clear of the other bowls, the tool holder's and the door's
    zones, outside the staging spot and within the pull's reach (so it can be pulled again); None
    when there is no such point (then the fault does not strike)."""
    t, lay = sit.target, sit.layout
    sx, sy = lay.staging_xy
    others = [b for b in sit.state.table_bowls if b.color != t.color]
    for f in SHORT_PULL_FRACTIONS:
        x, y = t.x + (sx - t.x) * f, t.y + (sy - t.y) * f
        if lay.staging_distance(x, y) < lay.staging_clearance / 2:
            continue
        if any(math.hypot(x - b.x, y - b.y) < 2 * lay.bowl_radius + CLEAR for b in others):
            continue
        if lay.blocks_holder(x, y) or lay.blocks_door(x, y) or not lay.reachable(S.PULL_BOWL_CLOSER, x, y):
            continue
        return x, y
    return None


def applies(fault: Fault, sit: Situation) -> bool:
    """Whether ``fault`` can strike this execution of its skill (which would go as intended)."""
    if fault.way == SHORT_SCOOP:  # a pile of two or more; a spoonful of one ball then withdraws it (FaultPlan.withdraw)
        t = sit.target
        return not t.tofu and t.amount_of(t.main_topping) >= 2
    if fault.way == PART_MISS:
        ld = sit.state.load
        return ld is not None and ld.topping != TOFU and ld.balls >= 2
    if fault.way == SHORT_PULL:
        return short_pull_point(sit) is not None
    return True


# --- an episode's faults ------------------------------------------------------------------------------
@dataclass
class Injected:
    step: int
    fault: str
    skill: str
    effect: str = ""  # what the world says happened (filled in after the execution)

    def to_dict(self) -> dict:
        return {"step": self.step, "fault": self.fault, "skill": self.skill, "effect": self.effect}


@dataclass
class FaultPlan:
    """The faults of one episode: ``rates`` (name -> P), drawn with ``seed`` and ``task_id``.
    The episode loop sets :attr:`step` before each execution; a world calls :meth:`strike`
    with the course the spec chose and takes the course it returns."""

    rates: dict[str, float]
    seed: int
    task_id: str
    step: int = 0
    injected: list[Injected] = field(default_factory=list)

    def strike(self, sit: Situation, aff, course: Course) -> Course:
        if course.way != DO or not aff.feasible:
            return course
        k = S.kind(sit.skill)
        struck = {i.fault for i in self.injected}
        for name, p in self.rates.items():
            f = FAULTS[name]
            if f.skill != k or name in struck or p <= 0.0 or not applies(f, sit):
                continue
            if draw(self.seed, self.task_id, self.step, name) < p:
                self.injected.append(Injected(self.step, name, sit.skill))
                return Course(f.way, name)
        return course

    def withdraw(self) -> None:
        """The fault struck at this step found nothing to act on (a short scoop of a spoonful of
        one ball keeps that ball): the execution went as intended, so the fault did not strike; it
        is not recorded, adds no steps, and may strike a later chance."""
        if self.injected and self.injected[-1].step == self.step and not self.injected[-1].effect:
            self.injected.pop()

    def settle(self, effect: str) -> int:
        """After an execution: the effect of a fault struck at this step is recorded; returns the
        steps its recovery adds to the budget (0 when none struck)."""
        last = self.injected[-1] if self.injected else None
        if last is None or last.step != self.step or last.effect:
            return 0
        last.effect = effect
        return FAULTS[last.fault].recovery_steps


def untaken(world_class, names, settings=None) -> list[str]:
    """Those of the faults ``names`` that can never strike in episodes of ``world_class`` with
    the run ``settings`` (e.g. ``{"physics": "full"}``): every one when the class does not declare
    ``takes_faults``; else those its ``faults_taken(settings)`` leaves out
    (:meth:`quarc.world.interface.World.faults_taken`: a world that executes only some fault
    courses, or only in some of its modes). The built-in worlds execute every fault in every mode
    (``tests/test_faults_sim.py`` strikes each one at P = 1 in the symbolic world and in MuJoCo
    ``fast`` and ``full``)."""
    names = list(names)
    if not world_class.takes_faults:
        return names
    ok = set(world_class.faults_taken(dict(settings or {})))
    return [n for n in names if n not in ok]


def check_world(world: str, world_class, names, settings=None) -> None:
    """One line (:class:`QuarcError`) before the run when some of the faults ``names`` could
    never strike in the ``world`` world with these ``settings``: rather that than a run with
    ``--faults`` in which they silently do nothing."""
    names = list(names)
    if not names:
        return
    if not world_class.takes_faults:
        raise QuarcError(f"the {world} world does not support --faults (its class declares takes_faults = False)")
    left = untaken(world_class, names, settings)
    if left:
        taken = set(world_class.faults_taken(dict(settings or {})))
        mode = ", ".join(f"{k} {v}" for k, v in sorted((settings or {}).items()))
        can = ", ".join(n for n in FAULTS if n in taken) or "none"
        raise QuarcError(f"--faults {' '.join(left)}: cannot strike in the {world} world"
                         f"{' with ' + mode if mode else ''} (faults it executes there: {can})")


def install(world, plan: FaultPlan | None) -> None:
    """Give ``world`` the episode's faults; a world that cannot take them is a clear error."""
    if plan is None:
        return
    if not world.takes_faults:
        raise QuarcError(f"the {type(world).__name__} world does not support --faults")
    world.faults = plan
