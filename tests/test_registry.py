"""The one plugin registry (quarc.registry) and what is found through it."""

from collections import OrderedDict
from importlib import metadata

import pytest

from quarc.errors import QuarcError, UnknownNameError
from quarc.registry import PluginError, Registry

pytestmark = pytest.mark.unit  # pure units: make test-fast


class Thing:
    run_settings = ("size",)

    def __init__(self, name, size=1, colour="red"):
        self.name, self.size, self.colour = name, size, colour


def test_names_by_object_or_string_and_did_you_mean():
    r = Registry("gadget")
    r.register("thing", Thing, description="a thing")
    r.register("later", "collections:OrderedDict")
    assert r.names() == ["later", "thing"] and "thing" in r and "nope" not in r
    assert not r.entry("later").loaded
    assert r.load("later") is OrderedDict and r.entry("later").loaded  # imported on first use
    assert r.create("thing", "a").name == "a" and r.entry("thing").description == "a thing"
    with pytest.raises(UnknownNameError, match="unknown gadget 'thnig'; did you mean 'thing'"):
        r.load("thnig")
    with pytest.raises(ValueError):
        r.register("bad", "no colon here")
    r.unregister("later")
    assert r.names() == ["thing"]


def test_a_target_that_cannot_be_imported_is_an_error_that_names_it():
    r = Registry("gadget")
    r.register("gone", "quarc_no_such_module:Thing")
    r.register("typo", "collections:OrderdDict")
    with pytest.raises(PluginError, match="gadget 'gone' is not available"):
        r.load("gone")
    with pytest.raises(QuarcError, match="OrderdDict"):
        r.load("typo")


def test_entry_points_add_names_and_code_wins(monkeypatch):
    class EP:
        def __init__(self, name, value):
            self.name, self.value = name, value

    eps = [EP("plugged", "collections:OrderedDict"), EP("thing", "quarc_no_such_module:X")]
    monkeypatch.setattr(metadata, "entry_points", lambda group: eps if group == "test.gadgets" else [])
    r = Registry("gadget", group="test.gadgets")
    r.register("thing", Thing)
    assert r.names() == ["plugged", "thing"]
    assert r.load("plugged") is OrderedDict and r.load("thing") is Thing
    assert r.entry("plugged").origin == "entry point test.gadgets"


def test_a_run_passes_only_the_settings_a_target_declares():
    r = Registry("gadget")
    r.register("thing", Thing)
    t = r.create_for_run("thing", {"size": 3, "colour": "blue", "speed": 9}, "a")
    assert (t.size, t.colour) == (3, "red")
    r.register("plain", lambda name: name)  # declares nothing: gets nothing
    assert r.create_for_run("plain", {"size": 3}, "b") == "b"


def test_planners_take_their_run_settings_from_their_class():
    """The runner builds every planner the same way; what each takes is declared by its class."""
    from quarc.eval.runner import EvalConfig, planner_settings
    from quarc.models.scripted import ScriptedModel
    from quarc.planners import create_for_run

    cfg = EvalConfig(model="scripted", temperature=0.3, max_tokens=77, max_replans=2, samples=4, constrain=True)
    settings = planner_settings(cfg)
    m = ScriptedModel([])
    sa = create_for_run("cot-sc-sa", settings, m)
    assert (sa.max_replans, sa.params.temperature, sa.params.max_tokens, sa.constrain, sa.model) == (2, 0.3, 77, True, m)
    sc = create_for_run("sc-sample", settings, m)
    assert (sc.samples, sc.params.temperature) == (4, 0.7)  # it samples at its own temperature
    cot = create_for_run("cot", settings, m)
    assert cot.params.temperature == 0.3 and not hasattr(cot, "max_replans")
    oracle = create_for_run("oracle", settings, m)  # takes no model and no setting
    assert oracle.name == "oracle"


def test_worlds_and_suites_are_found_by_name():
    from quarc.suites import load_tasks
    from quarc.tasks.sources import SUITES
    from quarc.world.symbolic import SymbolicWorld
    from quarc.world.worlds import WORLDS, create_for_run, make_world

    task = load_tasks("quarc").tasks[0]
    assert isinstance(make_world("symbolic", task), SymbolicWorld)
    assert isinstance(create_for_run("symbolic", task, {"physics": "full"}), SymbolicWorld)  # takes no physics
    with pytest.raises(UnknownNameError, match="did you mean 'symbolic'"):
        make_world("symbolik", task)
    assert "quarc" in SUITES and "mujoco" in WORLDS


def test_every_command_module_is_registered_and_loads():
    from quarc.apps.cli import COMMANDS, build_parser

    assert COMMANDS.names() == ["eval", "models", "robustness", "sim", "tasks", "web"]
    COMMANDS.register("missing", "quarc.apps.no_such_commands:add_parsers")
    try:
        with pytest.raises(PluginError, match="command module 'missing'"):
            build_parser()
    finally:
        COMMANDS.unregister("missing")
    build_parser()
