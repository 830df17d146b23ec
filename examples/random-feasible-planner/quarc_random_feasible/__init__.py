"""A planner plugin for quarc: at each step, a uniformly random skill among those that the
affordance check accepts in the current state, DONE at the last step of the budget.

It reads only what every planner is given (the task's skill set and the affordance check of the
observation), never the task's answer or the world state, so it is a fair lower bound: what a
planner gets from the affordance check alone, without understanding the instruction. The draws
depend only on ``seed``, the task id and the step, so a run is reproducible.
"""

from __future__ import annotations

import hashlib
import random
from typing import Annotated

from pydantic import Field

from quarc.planners.base import Decision, Observation, Planner
from quarc.planners.options import NoOptions
from quarc.tasks.skills import DONE

__all__ = ["RandomFeasibleOptions", "RandomFeasiblePlanner"]


class RandomFeasibleOptions(NoOptions):
    """The options the planner takes, as a strict schema: quarc checks them before the run (an
    unknown one is refused with "did you mean", ``seed="3"`` or ``seed=-1`` with one line)."""

    seed: Annotated[int, Field(ge=0)] = 0


class RandomFeasiblePlanner(Planner):
    """A random feasible skill per step (``quarc eval --planner random-feasible``)."""

    name = "random-feasible"
    needs_model = False  # no model: quarc refuses model settings for it
    uses_image = False
    run_settings = ()  # it takes none of --temperature, --max-tokens, ...
    option_schema = RandomFeasibleOptions

    def __init__(self, seed: int = 0):
        self.seed = seed

    def act(self, obs: Observation) -> Decision:
        if obs.step >= obs.step_limit:
            return Decision(DONE, {"source": "random-feasible", "note": "last step of the budget"})
        feasible = [s for s in obs.skills if s != DONE and obs.check(s).feasible]
        if not feasible:
            return Decision(DONE, {"source": "random-feasible", "note": "no feasible skill"})
        digest = hashlib.sha256(f"{self.seed}:{obs.task_id}:{obs.step}".encode()).digest()
        skill = random.Random(digest).choice(feasible)
        return Decision(skill, {"source": "random-feasible", "feasible": feasible})
