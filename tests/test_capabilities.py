"""Capabilities on the protocols (issue 32, item 6): what a world or a planner can do is what its
class declares (quarc.world.interface.World, quarc.planners.base.Planner), never its name, so a
plugin declaring a capability gets the behaviour."""

from __future__ import annotations

import numpy as np
import pytest

from quarc.apps.cli import main
from quarc.apps.web.commands import check_human
from quarc.errors import QuarcError
from quarc.eval.runconfig import check_config
from quarc.eval.runner import EvalConfig, planner_settings
from quarc.models.registry import default_constrain
from quarc.planners import registry as planners
from quarc.planners.base import Decision, Planner
from quarc.registry import PluginError
from quarc.tasks.skills import DONE
from quarc.world import worlds
from quarc.world.symbolic import SymbolicWorld

pytestmark = pytest.mark.unit  # pure units: make test-fast


class PaintedWorld(SymbolicWorld):
    """A plugin world that renders (a flat grey image) and takes a physics setting."""

    renders = True
    records_video = False
    run_settings = ("physics",)

    def __init__(self, task, physics="fast"):
        super().__init__(task)
        self.physics = physics

    def render(self, width=None, height=None):
        return np.full((height or 90, width or 160, 3), 128, dtype=np.uint8)


class FilmedWorld(SymbolicWorld):
    """A plugin world that records video (it declares so; this test never records)."""

    records_video = True


class Undeclared:  # a world class that declares none of its capabilities
    def __init__(self, task):
        self.task = task


@pytest.fixture
def plugin_worlds():
    for name, cls in (("painted", PaintedWorld), ("filmed", FilmedWorld), ("undeclared", Undeclared)):
        worlds.WORLDS.register(name, cls)
    try:
        yield
    finally:
        for name in ("painted", "filmed", "undeclared"):
            worlds.WORLDS.unregister(name)


def cfg(tmp_path, **kw):
    base = dict(tasks="quarc", planners=["oracle"], sim="symbolic", image_size=None, out=str(tmp_path / "r"),
                progress=False, cache="off", limit=1)
    return EvalConfig(**{**base, **kw})


def test_a_plugin_world_gets_what_its_class_declares(tmp_path, plugin_worlds):
    check_config(cfg(tmp_path, sim="painted", physics="full"))  # it takes physics: not idle
    with pytest.raises(QuarcError, match="--physics full is a MuJoCo setting; the filmed world takes no physics"):
        check_config(cfg(tmp_path, sim="filmed", physics="full"))
    check_config(cfg(tmp_path, sim="filmed", video=True))  # it records video
    with pytest.raises(QuarcError, match="--video records MuJoCo episodes; the painted world records no video"):
        check_config(cfg(tmp_path, sim="painted", video=True))
    check_config(cfg(tmp_path, sim="painted", faults={"scoop-empty": 0.5}))  # it takes faults (SymbolicWorld's)


def test_the_gym_env_takes_any_registered_world_and_renders_when_it_declares_so(plugin_worlds):
    from quarc.gym import QuarcEnv

    env = QuarcEnv(task="general_easy/1", sim="painted", image_size=(32, 16))
    obs, _ = env.reset(seed=0)
    assert obs["image"].shape == (16, 32, 3) and env.world.physics == "fast"
    assert "image" not in QuarcEnv(task="general_easy/1", sim="filmed").reset(seed=0)[0]
    env.close()


def test_a_world_class_that_declares_no_capabilities_is_refused_by_name(plugin_worlds):
    with pytest.raises(PluginError, match="the world 'undeclared' does not declare takes_faults, renders, "
                                          "records_video, run_settings"):
        worlds.WORLDS.load("undeclared")


class Person(Planner):
    """A plugin planner played by a person (it never gets one here)."""

    name = "person"
    needs_person = True

    def act(self, obs):  # pragma: no cover - never reached: the run is refused first
        return Decision(DONE)


class DuckPlanner:  # a planner class that is no Planner subclass and declares nothing
    name = "duck"


def test_a_plugin_planner_that_needs_a_person_is_served_in_one_local_worker(tmp_path, capsys):
    planners.register("person", Person)
    try:
        assert planners.needs_person("person") and not planners.needs_person("oracle")
        argv = ["eval", "--planner", "person", "--sim", "symbolic", "--image-size", "none", "--out", str(tmp_path / "r")]
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert "the planner 'person' needs a person at the web app: add --serve" in err
        with pytest.raises(QuarcError, match="the planner 'person' plays in the serving process"):
            check_human(cfg(tmp_path, planners=["person"], workers=2))
        check_human(cfg(tmp_path, planners=["person"], workers=1))
    finally:
        planners.PLANNERS.unregister("person")


def test_a_planner_class_that_is_no_planner_must_declare_its_capabilities():
    planners.register("duck", DuckPlanner)
    try:
        with pytest.raises(PluginError, match="the planner 'duck' does not declare needs_model, uses_image, "
                                              "needs_person, run_settings"):
            planners.needs_model("duck")
    finally:
        planners.PLANNERS.unregister("duck")
    planners.register("factory", lambda **kw: Person())  # a factory function: the base class's defaults
    try:
        assert not planners.needs_person("factory") and not planners.needs_model("factory")
    finally:
        planners.PLANNERS.unregister("factory")


@pytest.mark.parametrize("spec, on", [(None, True), ("local", True), ("local:/models/x.gguf", True),
                                      ("gpt-4o", False), ("replay:cache.sqlite", False), ("openai:local", False)])
def test_one_rule_decides_the_grammar_default_for_eval_and_models_try(tmp_path, spec, on):
    assert default_constrain(spec) is on
    if spec is not None:
        assert planner_settings(cfg(tmp_path, model=spec))["constrain"] is on


def test_a_run_shows_the_physics_of_a_world_that_takes_it(plugin_worlds):
    from quarc.eval.paper import where
    from quarc.world.worlds import world_label

    assert world_label("painted", "full") == "painted (full)" and world_label("filmed", "full") == "filmed"
    assert world_label("symbolic", "fast") == "symbolic" and world_label("gone", "fast") == "gone"
    assert where("quarc", "painted", "fast") == "tasks quarc, world painted (fast)"
