"""The planner interface: an observation in, a decision (skill + trace) out, once per step."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from quarc.planners.stats import StepStats
from quarc.tasks.model import Task
from quarc.world.dynamics import Outcome
from quarc.world.preconditions import Affordance
from quarc.world.state import WorldState


def encode_png(rgb) -> bytes:
    """PNG bytes of an H x W x 3 uint8 array (lossless: they decode to exactly these pixels).

    fpng writes a standard PNG (one deflate stream, any decoder reads it) about 15x faster than
    libpng or Pillow at their fastest level, for files about 10 % larger: at 1920x1080 4 ms
    instead of 63-85 ms per frame on this project's test machine (docs/PERFORMANCE.md)."""
    import fpng  # the fast PNG writer (sim extra): only when a world renders
    import numpy as np  # the sim extra: only when a world renders

    return fpng.from_ndarray(np.ascontiguousarray(rgb, dtype=np.uint8))


@dataclass(frozen=True)
class Observation:
    """What a planner sees before choosing step ``step`` (1-based).

    Model-based planners use ``instruction``, ``objects``, ``skills``, ``history`` and ``image``
    (the paper's inputs) and ``check`` (the affordance module). ``state`` is the world state
    snapshot; only privileged planners (``oracle``) read it.
    """

    task_id: str
    instruction: str
    objects: tuple[str, ...]  # "white bowl (with kidney beans)", ...
    skills: tuple[str, ...]  # the task's skill set, in lettering order
    step: int
    step_limit: int
    history: tuple[str, ...]  # skills executed so far
    outcomes: tuple[Outcome, ...]  # what each of them did
    state: WorldState
    check: Callable[[str], Affordance]
    image: Any = None  # PNG bytes (or an H x W x 3 uint8 array, see encode_png), when the world renders
    image_path: str | None = None
    verification: tuple[tuple[str, ...], ...] = ()  # per executed skill: what its verification found wrong (quarc.world.verify)


@dataclass
class Decision:
    """The skill a planner chose, the ``trace`` of how (JSON-able: kept in the run's traces and
    shown by the web app), and the typed ``stats`` of the choice (its model calls, tokens, cost,
    discrepancy, replans: :class:`~quarc.planners.stats.StepStats`; None: a step that made no
    call and no replan). The result rows count only ``stats``, never the trace."""

    skill: str
    trace: dict = field(default_factory=dict)
    stats: StepStats | None = None

    def __post_init__(self):
        if self.stats is None:
            self.stats = StepStats()
        elif not isinstance(self.stats, StepStats):
            raise TypeError(f"Decision.stats is a quarc.planners.stats.StepStats, not {type(self.stats).__name__}")


class Planner:
    """Base class. Subclasses set ``name`` and implement :meth:`act`.

    A planner says what it needs from a run as class attributes (its capabilities; the run and
    the CLI decide by them, never by the planner's name): ``needs_model`` (it is given
    ``model=``), ``uses_image`` (its observations carry the camera image), ``needs_person`` (a
    person chooses at the web app: the run serves it, in one local worker) and
    ``run_settings``, the names of the run's settings it takes as keyword arguments (of
    ``temperature``, ``max_tokens``, ``constrain``, ``max_replans``, ``samples``). A registered
    factory that is not a subclass has these defaults (:mod:`quarc.planners.registry`).
    """

    name = "planner"
    uses_image = False
    needs_model = False
    needs_person = False
    run_settings: tuple[str, ...] = ()

    def reset(self, task: Task) -> None:
        """Start a new episode of ``task``. Model-based planners must not read ``task.answer``."""
        self.task = task

    def act(self, obs: Observation) -> Decision:  # pragma: no cover - interface
        raise NotImplementedError


#: The capabilities a planner class declares (class attributes; :class:`Planner` has defaults).
CAPABILITIES = ("needs_model", "uses_image", "needs_person", "run_settings")
