"""Planners that follow a fixed list of skills: a given plan, or the task's reference answer."""

from __future__ import annotations

from quarc.planners.base import Decision, Observation, Planner
from quarc.planners.options import NoOptions, ScriptedOptions
from quarc.tasks.model import Task
from quarc.tasks.skills import DONE


class ScriptedPlanner(Planner):
    """Emits ``plan`` one skill per step, then DONE."""

    name = "scripted"
    option_schema = ScriptedOptions

    def __init__(self, plan=()):
        self.plan = list(plan)

    def reset(self, task: Task) -> None:
        super().reset(task)
        self._i = 0

    def act(self, obs: Observation) -> Decision:
        if self._i < len(self.plan):
            skill = self.plan[self._i]
            self._i += 1
            return Decision(skill, {"source": "script", "index": self._i})
        return Decision(DONE, {"source": "script", "note": "end of plan"})


class ReferencePlanner(ScriptedPlanner):
    """Replays the task's reference answer."""

    name = "reference"
    option_schema = NoOptions  # the plan is the task's reference answer

    def __init__(self):
        super().__init__()

    def reset(self, task: Task) -> None:
        self.plan = list(task.answer)
        super().reset(task)
