"""What an episode holds between two steps: no observation (and so no PNG) of a step already decided."""

import gc
import weakref

import pytest

from quarc.eval.episode import run_episode
from quarc.models.base import Completion
from quarc.planners import create
from quarc.planners.base import Decision, Planner
from quarc.tasks.skills import DONE
from quarc.world.symbolic import SymbolicWorld
from tests.test_planners_llm import seq

pytestmark = pytest.mark.unit

np = pytest.importorskip("numpy")
pytest.importorskip("fpng")  # observation images are encoded with it (the sim extra)

PNG = b"\x89PNG\r\n\x1a\n"


class ImagingWorld(SymbolicWorld):
    """The symbolic world with a camera: a noisy frame (so that its PNG is large), and a probe
    called as each skill starts executing."""

    renders = True

    def __init__(self, task, probe):
        super().__init__(task)
        self.probe = probe
        self.rng = np.random.default_rng(0)

    def render(self, width=None, height=None):
        return self.rng.integers(0, 256, size=(height, width, 3), dtype=np.uint8)

    def execute(self, skill):
        self.probe()
        return super().execute(skill)


class Remembering(Planner):
    """Plays the reference and keeps a weak reference to every observation it was given."""

    name = "remembering"
    uses_image = True

    def reset(self, task):
        super().reset(task)
        self.seen: list[weakref.ref] = []

    def act(self, obs):
        assert obs.image[:8] == PNG
        self.seen.append(weakref.ref(obs))
        k = obs.step - 1
        return Decision(self.task.answer[k] if k < len(self.task.answer) else DONE)


def test_an_episode_executing_a_skill_holds_no_observation_of_its_own(v1):
    task = v1.get("general_easy/4")
    planner = Remembering()
    alive: list[int] = []

    def probe():  # the skill chosen at this step runs now: its observation has served its purpose
        gc.collect()
        alive.append(sum(r() is not None for r in planner.seen))

    ep = run_episode(task, planner, ImagingWorld(task, probe), image_size=(64, 48), image_sink=lambda s, png: None)
    assert ep.verdict.success and ep.plan == [*task.answer]
    assert len(alive) == len(task.answer) - 1 and alive == [0] * len(alive), alive


def _reachable_bytes(root, skip) -> list[bytes]:
    """Every bytes or str object of 1 kB or more reachable from ``root`` (not through ``skip``)."""
    seen, todo, out = {id(x) for x in skip}, [root], []
    while todo:
        x = todo.pop()
        if id(x) in seen:
            continue
        seen.add(id(x))
        if isinstance(x, (bytes, bytearray, str)):
            if len(x) >= 1024:
                out.append(x)
            continue
        todo += gc.get_referents(x)
    return out


@pytest.mark.parametrize("size", [(64, 48), (320, 240)])
def test_the_planner_keeps_no_image_between_steps(v1, size):
    """What cot-sc-sa keeps from step to step (buffer, feedback, prompt) does not grow with the
    observation image: no PNG bytes or base64 of one outlives the call that sent it."""
    task = v1.get("general_easy/4")
    ref = list(task.answer)
    kept: list[int] = []

    class Model:
        name = "m"

        def complete(self, messages, params):
            assert messages[1].images and messages[1].images[0][:8] == PNG
            step = messages[1].text.rstrip().count("Iteration")
            return Completion(text=seq(task, step, ref[step - 1:]), model="m", prompt_tokens=1, completion_tokens=1)

    planner = create("cot-sc-sa", model=Model())

    def probe():
        big = _reachable_bytes(planner, skip=(planner.model, type(planner)))
        kept.append(sum(len(b) for b in big if (b[:8] == PNG if isinstance(b, bytes) else "base64," in b)))

    ep = run_episode(task, planner, ImagingWorld(task, probe), image_size=size, image_sink=lambda s, png: None)
    assert ep.verdict.success
    assert kept == [0] * (len(ref) - 1)
