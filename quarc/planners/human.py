"""A person as the planner: the human baseline.

The episode loop asks :class:`HumanPlanner` for a skill as it asks any planner. The planner
posts a :class:`Turn` (what a model planner would get: the instruction, the object list, the
lettered skill set, the image path, the feedback so far, and the very prompt text of
``cot-sc-sa``) on a :class:`Desk` and waits for the person's choice, which a user interface (the
web app, ``quarc play``) reads from the desk and answers. Each choice goes through the same
affordance check as ``cot-sc-sa``: an infeasible skill is not executed; its structured feedback
is added to the turn and the person chooses again. The trace records every choice.

The desk is a rendezvous inside one process: the episode must run in the process that serves
the person (``--workers 1``, local backend). The serving command makes the desk, gives it to
its web app and to the run (``run_eval(cfg, desk=desk)``), which hands it to every planner that
needs a person; a ``HumanPlanner`` built without one has a desk nobody attends: its episode ends
with the error that it needs a person.
"""

from __future__ import annotations

import threading
import time
from dataclasses import asdict, dataclass, field

from quarc.errors import QuarcError
from quarc.gate import waiting
from quarc.planners.base import Decision, Observation, Planner
from quarc.planners.stats import StepStats
from quarc.planners.llm import CoTSCSAPlanner
from quarc.planners.parsing import lettered
from quarc.planners.prompts import PromptSet, render_user
from quarc.tasks.model import Task
from quarc.tasks.skills import DONE
from quarc.world.affordance import DONE_AFFORDANCE


@dataclass(frozen=True)
class Turn:
    """One request for a decision. ``number`` grows with every turn a desk posts."""

    number: int
    task_id: str
    step: int
    step_limit: int
    instruction: str
    objects: tuple[str, ...]
    object_list: str  # the object list as the prompt writes it
    skills: tuple[str, ...]
    labels: tuple[str, ...]  # "A. grasp spoon", ... (the prompt's lettering)
    history: tuple[tuple[str, str], ...]  # (skill, effect) of the steps so far
    image_path: str | None  # the observation image, relative to the run folder
    feedback: tuple[str, ...]  # affordance feedback of this episode so far, as the prompt gives it
    rejected: tuple[dict, ...]  # this step's infeasible choices (Affordance.to_dict())
    prompt: str  # the user prompt ``cot-sc-sa`` would send now

    def to_dict(self) -> dict:
        return asdict(self)


class DeskClosed(QuarcError):
    """The user interface went away while an episode waited for a person."""


@dataclass
class Desk:
    """Thread-safe: the episode thread posts turns and waits; the interface reads and answers.

    ``phase``: ``idle`` (no episode yet), ``starting`` (an episode began, no turn yet),
    ``waiting`` (a turn waits for a choice), ``checking`` (a choice is being checked and
    executed), ``closed``.
    """

    attached: bool = False
    phase: str = "idle"
    turn: Turn | None = None
    episode: int = 0  # episodes begun on this desk
    task_id: str | None = None
    planner: str | None = None  # the name of the planner the person plays as in this episode
    last: dict | None = None  # the last choice: {"skill", "step", "turn"}
    _numbers: int = 0
    _choice: str | None = None
    _cv: threading.Condition = field(default_factory=threading.Condition, repr=False)

    def attach(self) -> None:
        with self._cv:
            self.attached = True
            if self.phase == "closed":
                self.phase = "idle"

    def close(self) -> None:
        """No one will answer any more: a waiting planner raises :class:`DeskClosed`."""
        with self._cv:
            self.attached = False
            self.phase = "closed"
            self._cv.notify_all()

    def begin(self, task_id: str, planner: str | None = None) -> None:
        """A new episode of ``task_id``, played as the planner named ``planner``."""
        with self._cv:
            self.episode += 1
            self.task_id = task_id
            self.planner = planner
            self.turn = None
            self.last = None
            if self.phase != "closed":
                self.phase = "starting"
            self._cv.notify_all()

    def ask(self, **fields) -> str:
        """Post a turn and block until the person chooses; returns the skill."""
        with waiting(), self._cv:  # a person holds no core of the process
            if not self.attached:
                raise DeskClosed("the planner 'human' needs a person at the web app: "
                                 "run it with --serve (quarc play, or quarc eval --planner human --serve)")
            self._numbers += 1
            self.turn = Turn(number=self._numbers, **fields)
            self._choice = None
            self.phase = "waiting"
            self._cv.notify_all()
            while self._choice is None:
                if self.phase == "closed":
                    raise DeskClosed("the web app stopped while the episode waited for a person")
                self._cv.wait(0.5)  # a timeout keeps Ctrl-C responsive
            choice, self._choice = self._choice, None
            return choice

    def choose(self, number: int, skill: str) -> str | None:
        """The person's answer to turn ``number``; returns why it is refused, or None when taken."""
        with self._cv:
            if self.phase != "waiting" or self.turn is None:
                return "no decision is being waited for"
            if number != self.turn.number:
                return "that choice was for an earlier turn"
            if skill not in self.turn.skills:
                return f"{skill!r} is not in this task's skill set"
            self._choice = skill
            self.last = {"skill": skill, "step": self.turn.step, "turn": number}
            self.phase = "checking"
            self._cv.notify_all()
            return None

    def done_checking(self) -> None:
        with self._cv:
            if self.phase == "checking":
                self.phase = "executing"
            self._cv.notify_all()

    def snapshot(self) -> dict:
        with self._cv:
            return {"phase": self.phase, "turn": self.turn, "episode": self.episode, "task_id": self.task_id,
                    "planner": self.planner, "last": dict(self.last) if self.last else None, "attached": self.attached}

    def wait_change(self, number: int | None, timeout: float, executing: bool = True) -> None:
        """Block (at most ``timeout`` s) until the desk has left turn ``number`` behind: a new
        turn, a new episode, or the end; with ``executing=False`` the start of the execution
        is enough (a choice of DONE: the episode is over, its judging comes next)."""
        end = time.monotonic() + timeout
        busy = ("checking", "executing") if executing else ("checking",)
        with self._cv:
            while time.monotonic() < end:
                current = self.turn.number if self.turn else None
                if self.phase not in busy and (self.phase != "waiting" or current != number):
                    return
                self._cv.wait(min(0.2, max(0.0, end - time.monotonic())))


class HumanPlanner(Planner):
    """A person chooses every skill at a user interface attached to ``desk``."""

    name = "human"
    needs_person = True
    uses_image = False  # the person sees the saved observation image (``Observation.image_path``)

    def __init__(self, desk: Desk | None = None, **_ignored):
        self.desk = desk if desk is not None else Desk()  # nobody attends it: the episode says it needs a person

    def reset(self, task: Task) -> None:
        super().reset(task)
        self.feedback: list[str] = []
        self.desk.begin(task.id, self.name)

    def _prompt(self, obs: Observation) -> str:
        return render_user(PromptSet(), CoTSCSAPlanner.mode, obs, self.feedback, obs.image_path is not None)

    def act(self, obs: Observation) -> Decision:
        trace: dict = {"planner": self.name, "source": "person", "affordance": []}
        effects = [o.effect for o in obs.outcomes]
        rejected: list[dict] = []
        t0 = time.perf_counter()
        while True:
            skill = self.desk.ask(
                task_id=obs.task_id, step=obs.step, step_limit=obs.step_limit, instruction=obs.instruction,
                objects=tuple(obs.objects), object_list=repr(list(obs.objects)), skills=tuple(obs.skills),
                labels=tuple(lettered(obs.skills)), history=tuple(zip(obs.history, effects)),
                image_path=obs.image_path, feedback=tuple(self.feedback), rejected=tuple(rejected),
                prompt=self._prompt(obs))
            if skill == DONE:
                trace["affordance"].append(DONE_AFFORDANCE.to_dict())
                break
            aff = obs.check(skill)  # the affordance module of cot-sc-sa
            trace["affordance"].append(aff.to_dict())
            if aff.feasible:
                break
            self.feedback.append(f"In iteration {obs.step}, {aff.feedback}")
            rejected.append(aff.to_dict())
        self.desk.done_checking()
        trace.update(replans=len(rejected), feedback=list(self.feedback), think_s=round(time.perf_counter() - t0, 3))
        return Decision(skill, trace, StepStats(replans=len(rejected)))
