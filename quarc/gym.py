"""A Gymnasium environment over QuARC tasks: skill actions, text-and-image observations.

``import quarc.gym`` registers ``quarc/QuARC-v0``; without that import,
``gymnasium.make("quarc.gym:quarc/QuARC-v0", task="obstacles/19")`` imports it itself.

- action: ``Discrete(MAX_SKILLS)``, an index into the task's skill set in lettering order
  (``A. scoop`` = 0 ...), padded; an index past the task's skills is a skill that does not exist
  (it has no effect). An action outside the space (``17``, ``-1``, ``1.9``, ``"3"``, ``True``)
  raises :class:`gymnasium.error.InvalidAction`; ``step`` before ``reset`` or after the episode
  ended (terminated or truncated) raises :class:`gymnasium.error.ResetNeeded`.
- reset options: ``{"task": id or Task}``; any other key raises :class:`gymnasium.error.Error`.
  So do constructor arguments out of range or misspelt (``sim="symbolc"``, ``extra_steps=-1``).
- ``faults`` and ``perturb`` (``["scoop-empty=0.5", "grasp-slip"]`` or ``{"scoop-empty": 0.5}``,
  the names and rates of ``quarc eval --faults`` / ``--perturb``): execution faults and a
  perturbed object list, drawn per episode from the seed passed to ``reset`` (then the same as
  ``quarc eval --seeds`` that seed gives), otherwise from the environment's random generator. A
  fault that strikes adds its recovery steps to the step limit; ``info["injected"]`` and
  ``info["perturbed"]`` say what struck.
- observation: ``{"text": the prompt-style scenario and the iterations so far}``, plus ``"image"``
  (H x W x 3 uint8) when the world renders (MuJoCo).
- reward: 1.0 when the episode ends and the judge says success, else 0.0. ``terminated`` when
  DONE is chosen, ``truncated`` at the step limit (reference + 3).
- info: ``predicates``, ``affordance`` of the action just taken (feasible, feedback),
  ``effect``, ``skills``, and at the end ``verdict`` (success, reasons).

An episode is :class:`quarc.eval.episode.EpisodeLoop`, the loop ``quarc eval`` runs, driven
by the actions.
"""

from __future__ import annotations

import string
from typing import Annotated, Literal

import gymnasium as gym
import numpy as np
from gymnasium import error, spaces
from pydantic import Field, ValidationError

from quarc.eval.episode import EpisodeLoop
from quarc.eval.robustness import robustness
from quarc.planners.parsing import display, lettered
from quarc.suites import load_tasks
from quarc.tasks.model import Task
from quarc.errors import QuarcError
from quarc.world.affordance import DONE_AFFORDANCE
from quarc.world.faults import check_world, parse_faults
from quarc.world.judge import EXTRA_STEPS
from quarc.world.perception import parse_perturbations
from quarc.world.predicates import evaluate
from quarc.strict import Lenient, one_line, unknown_key_message
from quarc.tasks.skills import DONE
from quarc.world.worlds import WORLDS, create_for_run

MAX_BOWLS = 6
MAX_SKILLS = 11 + MAX_BOWLS
CHARSET = string.printable
ENV_ID = "quarc/QuARC-v0"
RESET_OPTIONS = ("task",)


_Side = Annotated[int, Field(ge=16, le=7680)]


class _EnvArguments(Lenient):
    noun = "argument"
    tasks: Annotated[str, Field(min_length=1)]
    sim: Annotated[str, Field(min_length=1)]  # a registered world (checked against WORLDS below)
    physics: Literal["fast", "full"]
    image_size: tuple[_Side, _Side]
    render_mode: Literal["rgb_array"] | None
    extra_steps: Annotated[int, Field(ge=0, le=1000)]


def _rates(value, parse, what: str) -> dict[str, float]:
    """``faults`` / ``perturb`` as given (names with optional ``=P``, or name -> P) -> name -> P,
    checked as ``quarc eval`` checks its options."""
    if value is None:
        return {}
    if isinstance(value, str):
        raise error.Error(f"{ENV_ID}: {what} must be a list of NAME[=P] or a dict of name -> P, not a string")
    if isinstance(value, dict):
        items = []
        for k, v in value.items():
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise error.Error(f"{ENV_ID}: {what} {k!r}: P must be a number from 0 to 1, not {v!r}")
            items.append(f"{k}={v}")
    else:
        items = list(value)
    try:
        return parse(items)
    except QuarcError as e:
        raise error.Error(f"{ENV_ID}: {e}") from None


def _check_arguments(**kw) -> None:
    """The constructor's arguments, checked as every input of quarc is (a misspelt world or a
    negative step allowance would otherwise surface at ``reset``, or never)."""
    try:
        _EnvArguments.model_validate(kw)
    except ValidationError as e:
        raise error.Error(one_line(e, ENV_ID)) from None
    if kw["sim"] not in WORLDS:  # any registered world: built-in or a plugin's
        raise error.Error(f"{ENV_ID}: sim: {unknown_key_message(kw['sim'], WORLDS.names(), 'world')}")


class QuarcEnv(gym.Env):
    metadata = {"render_modes": ["rgb_array"], "render_fps": 2}

    def __init__(self, task: str | Task | None = None, tasks: str = "quarc", sim: str = "symbolic",
                 physics: str = "fast", image_size: tuple[int, int] = (320, 180), render_mode: str | None = None,
                 extra_steps: int = EXTRA_STEPS, faults=None, perturb=None):
        _check_arguments(tasks=tasks, sim=sim, physics=physics, image_size=tuple(image_size) if isinstance(
            image_size, (list, tuple)) else image_size, render_mode=render_mode, extra_steps=extra_steps)
        if task is not None and not isinstance(task, (str, Task)):
            raise error.Error(f"{ENV_ID}: task must be a task id or a Task, not {type(task).__name__}")
        self.faults = _rates(faults, parse_faults, "faults")
        self.perturb = _rates(perturb, parse_perturbations, "perturb")
        try:
            world = WORLDS.load(sim)  # what it can do is what its class declares (quarc.world.interface.World)
            if self.faults:
                settings = {k: v for k, v in {"physics": physics}.items() if k in world.run_settings}
                check_world(sim, world, self.faults, settings)
        except QuarcError as e:
            raise error.Error(f"{ENV_ID}: {e}") from None
        self._tasks_source = tasks
        self._suite = None if isinstance(task, Task) else load_tasks(tasks)
        self._fixed = task if isinstance(task, Task) else (self._suite.get(task) if task else None)
        self.sim, self.physics, self.image_size, self.extra_steps = sim, physics, tuple(image_size), extra_steps
        self.render_mode = render_mode
        self.action_space = spaces.Discrete(MAX_SKILLS)
        obs = {"text": spaces.Text(max_length=8192, charset=CHARSET)}
        self._renders = world.renders
        if self._renders:
            w, h = self.image_size
            obs["image"] = spaces.Box(0, 255, (h, w, 3), dtype=np.uint8)
        self.observation_space = spaces.Dict(obs)
        self.world = None
        self.task = None
        self.loop: EpisodeLoop | None = None
        self._ended = True  # no episode yet: step() needs reset() first

    # --- helpers ---------------------------------------------------------------------------
    @property
    def history(self) -> list[str]:
        return [s.skill for s in self.loop.steps] if self.loop else []

    @property
    def limit(self) -> int:
        return self.loop.limit

    def _text(self) -> str:
        skills = self.loop.skills
        letters = dict(zip(skills, lettered(skills)))
        lines = [f"Skill set: {lettered(skills)}", f"Initial object list: {list(self.loop.objects)}",
                 f"Instruction: {self.task.instruction}"]
        for i, s in enumerate(self.history, 1):
            lines.append(f"Iteration {i}: Output: {letters.get(s, display(s))}")
        text = "\n".join(lines)
        return "".join(c if c in CHARSET else "?" for c in text)[:8192]

    def _obs(self) -> dict:
        o = {"text": self._text()}
        if self._renders:
            img = self.world.render(*self.image_size)
            o["image"] = np.asarray(img, dtype=np.uint8)
        return o

    def _info(self) -> dict:
        info = {"task": self.task.id, "skills": list(self.loop.skills),
                "predicates": evaluate(self.world.state, self.world.layout), "step": len(self.history)}
        if self.faults:
            info["injected"] = [i.to_dict() for i in self.loop.faults.injected]
        if self.perturb:
            info["perturbed"] = list(self.loop.perturbed or [])
        return info

    # --- gym API ---------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        options = options or {}
        if not isinstance(options, dict):
            raise error.Error(f"reset options must be a dict, not {type(options).__name__}")
        for k in options:
            if k not in RESET_OPTIONS:
                raise error.Error(f"reset: {unknown_key_message(k, RESET_OPTIONS, 'option')}")
        if options.get("task") is not None and not isinstance(options["task"], (str, Task)):
            raise error.Error(f"reset option 'task' must be a task id or a Task, not {type(options['task']).__name__}")
        if options.get("task"):
            if isinstance(options["task"], str) and self._suite is None:  # made with a Task: read its source now
                self._suite = load_tasks(self._tasks_source)
            self.task = self._suite.get(options["task"]) if isinstance(options["task"], str) else options["task"]
        elif self._fixed is not None:
            self.task = self._fixed
        else:
            self.task = self._suite.tasks[int(self.np_random.integers(len(self._suite.tasks)))]
        if len(self.task.bowls) > MAX_BOWLS:
            raise ValueError(f"task {self.task.id} has more than {MAX_BOWLS} bowls")
        if self.world is not None:
            self.world.close()
        self.world = create_for_run(self.sim, self.task, {"physics": self.physics})
        extra: dict = {}
        if self.faults or self.perturb:  # the episode's draws: the seed given, else the env's generator
            s = seed if seed is not None else int(self.np_random.integers(2 ** 31 - 1))
            extra = robustness(self, self.task, s)  # what quarc eval gives an episode of this seed
        # no point-of-no-return search per step: an agent's random steps would make one at nearly every step
        self.loop = EpisodeLoop(self.task, self.world, extra_steps=self.extra_steps, no_return=False, **extra)
        self._ended = False
        return self._obs(), self._info()

    def _index(self, action) -> int:
        """The action as an index into the space; InvalidAction for anything else (no coercion)."""
        ok = (isinstance(action, (int, np.integer)) and not isinstance(action, (bool, np.bool_))) or (
            isinstance(action, np.ndarray) and action.shape == () and np.issubdtype(action.dtype, np.integer))
        if not ok or not self.action_space.contains(action):
            raise error.InvalidAction(f"action {action!r} is not in {self.action_space} (a whole number from 0 to "
                                      f"{self.action_space.n - 1})")
        return int(action)

    def step(self, action):
        if self._ended:
            raise error.ResetNeeded("the episode has ended (or not started): call reset() before step()")
        a = self._index(action)
        skills = self.loop.skills
        skill = skills[a] if 0 <= a < len(skills) else f"<no skill {a}>"
        info_extra: dict = {"skill": skill}
        rec = self.loop.record(skill)
        terminated = skill == DONE
        if not terminated:
            info_extra["affordance"] = rec.outcome.affordance.to_dict()
            info_extra["feedback"] = rec.outcome.affordance.feedback
            info_extra["effect"] = rec.outcome.effect
        else:
            info_extra["affordance"] = DONE_AFFORDANCE.to_dict()
            info_extra["feedback"] = ""
            info_extra["effect"] = "done"
        truncated = not terminated and len(self.loop.steps) >= self.loop.limit
        reward = 0.0
        info = {**self._info(), **info_extra}
        if terminated or truncated:
            self._ended = True
            v = self.loop.verdict()
            info["verdict"] = v.to_dict()
            reward = 1.0 if v.success else 0.0
        return self._obs(), reward, terminated, truncated, info

    def render(self):
        if self.render_mode == "rgb_array" and self.world is not None:
            return self.world.render(*self.image_size)
        return None

    def close(self):
        """Free the world; a ``step`` after it raises ``ResetNeeded`` (``reset`` starts anew)."""
        self._ended = True
        if self.world is not None:
            self.world.close()
            self.world = None


if ENV_ID not in gym.registry:
    gym.register(id=ENV_ID, entry_point="quarc.gym:QuarcEnv")
