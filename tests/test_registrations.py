"""No lower layer reaches a higher one by name: the checks of tests/test_layers.py for what the
import graph cannot see.

A registry (:mod:`quarc.registry`) maps a name to a ``"module:attr"`` string that is imported only
when the name is used, and an entry point in pyproject.toml does the same for a whole group. Both
are read here from the source:

- every ``"quarc.x...:attr"`` string in the code (a registration, a ``resolve`` target, a
  Gymnasium entry point), f-strings included, and every string that names a module of the
  package (``import_module``'s argument), must point to the layer of the module that holds it or
  below (the same order as the layers contract);
- every entry point of pyproject.toml must name a module that exists, in a group some module of
  the package reads (``Registry(..., group=...)``). An entry point whose target is above the
  registry's layer is a plugin point, found on request (the MuJoCo world, ``--sim mujoco``): no
  module below the target's layer may load every name of that group by itself (as the task
  checks once did: every read of a task file ran the judge), nor ask for that name literally
  (``WORLDS.load("mujoco")``, ``make_world("mujoco", ...)``).

The checker takes a tree (the package and its pyproject.toml), so that it is tried here on
small trees with the upward names the project once had.
"""

from __future__ import annotations

import ast
import re
import textwrap
import tomllib
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TARGET = re.compile(r"^(quarc(?:\.[\w*]+)*):([\w.*]+)$")
#: Registry methods that take a name and load what it points to.
LOADS = {"load", "create", "create_for_run", "entry"}


@dataclass(frozen=True)
class Tree:
    modules: dict[str, str]  # module name -> source text
    pyproject: dict

    @classmethod
    def read(cls, root: Path) -> Tree:
        mods = {}
        for p in (root / "quarc").rglob("*.py"):
            name = ".".join(p.relative_to(root).with_suffix("").parts).removesuffix(".__init__")
            mods[name] = p.read_text("utf-8")
        return cls(mods, tomllib.loads((root / "pyproject.toml").read_text("utf-8")))

    def ranks(self) -> dict[str, int]:
        """Top-level part of the package -> its layer, 0 at the bottom (the layers contract)."""
        contract = next(c for c in self.pyproject["tool"]["importlinter"]["contracts"] if c["type"] == "layers")
        return {m.strip("() ").removeprefix("quarc."): i
                for i, layer in enumerate(reversed(contract["layers"])) for m in re.split(r"[|:]", layer)}


def part(module: str) -> str | None:
    """The top-level part (``quarc.world.worlds`` -> ``world``); None for ``quarc`` itself and
    ``quarc.__main__``, which are no layer."""
    bits = module.split(".")
    return None if len(bits) < 2 or bits[1] in ("__main__", "*") or "*" in bits[1] else bits[1]


def _docstrings(tree: ast.AST) -> set[int]:
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)) and node.body:
            first = node.body[0]
            if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant):
                out.add(id(first.value))
    return out


def _group_keywords(tree: ast.AST) -> set[int]:
    """The ``group=`` strings of ``Registry(...)`` calls: entry-point group names, not modules."""
    return {id(k.value) for node in ast.walk(tree) if isinstance(node, ast.Call)
            for k in node.keywords if k.arg == "group" and isinstance(k.value, ast.Constant)}


def _text(node) -> str | None:
    """A string constant, or an f-string with ``*`` for each formatted part."""
    if isinstance(node, ast.Constant) and isinstance(node.value, str):
        return node.value
    if isinstance(node, ast.JoinedStr):
        return "".join(v.value if isinstance(v, ast.Constant) else "*" for v in node.values)
    return None


def named_targets(tree: Tree):
    """(holder module, target module, line, the string) for every module named by a string."""
    for mod, src in sorted(tree.modules.items()):
        t = ast.parse(src)
        skip = _docstrings(t) | _group_keywords(t)
        inner = {id(v) for n in ast.walk(t) if isinstance(n, ast.JoinedStr) for v in n.values}
        for node in ast.walk(t):
            if id(node) in skip or id(node) in inner:
                continue
            text = _text(node)
            if text is None:
                continue
            m = TARGET.match(text)
            if m:
                yield mod, m.group(1), node.lineno, text
            elif text in tree.modules and text != mod:
                yield mod, text, node.lineno, text


def upward_strings(tree: Tree) -> list[str]:
    ranks = tree.ranks()
    out = []
    for mod, target, line, text in named_targets(tree):
        a, b = part(mod), part(target)
        if a is None or b is None:
            continue
        if "*" not in target and target not in tree.modules:
            out.append(f"{mod}:{line} names {text!r}: there is no module {target}")
        elif ranks.get(b, -1) > ranks.get(a, -1):
            out.append(f"{mod}:{line} names {text!r}: {a} is below {b}")
    return out


def _registries(tree: Tree) -> dict[str, tuple[str, str]]:
    """Entry-point group -> (the module that reads it, the registry's variable there)."""
    out = {}
    for mod, src in tree.modules.items():
        for node in ast.walk(ast.parse(src)):
            if isinstance(node, ast.Assign) and isinstance(node.value, ast.Call):
                group = next((k.value.value for k in node.value.keywords if k.arg == "group"
                              and isinstance(k.value, ast.Constant)), None)
                if group and isinstance(node.targets[0], ast.Name):
                    out[group] = (mod, node.targets[0].id)
    return out


def _loads_whole_group(src: str, var: str) -> bool:
    """Whether ``src`` loads every name of the registry ``var`` (a loop or comprehension over
    ``var.names()`` / ``var.entries()`` that loads what it goes over)."""
    def over_names(it) -> bool:
        return (isinstance(it, ast.Call) and isinstance(it.func, ast.Attribute) and it.func.attr in ("names", "entries")
                and isinstance(it.func.value, ast.Name) and it.func.value.id == var)

    def loads(node) -> bool:
        return any(isinstance(c, ast.Call) and isinstance(c.func, ast.Attribute) and c.func.attr in LOADS
                   and isinstance(c.func.value, ast.Name) and c.func.value.id == var for c in ast.walk(node))

    for node in ast.walk(ast.parse(src)):
        if isinstance(node, ast.For):
            iters = [node.iter]
        elif isinstance(node, (ast.ListComp, ast.SetComp, ast.GeneratorExp, ast.DictComp)):
            iters = [g.iter for g in node.generators]
        else:
            continue
        if any(over_names(it) for it in iters) and loads(node):
            return True
    return False


def _asks_for(src: str, name: str) -> int | None:
    """The line where ``src`` (a module that uses the registry) asks for ``name`` literally: a
    call whose first argument is that name (``WORLDS.load("name")``, ``make_world("name", ...)``),
    or None."""
    for node in ast.walk(ast.parse(src)):
        if isinstance(node, ast.Call) and node.args and isinstance(node.args[0], ast.Constant) \
                and node.args[0].value == name:
            return node.lineno
    return None


def upward_entry_points(tree: Tree) -> list[str]:
    ranks = tree.ranks()
    readers = _registries(tree)
    out = []
    for group, entries in sorted(tree.pyproject.get("project", {}).get("entry-points", {}).items()):
        for name, value in sorted(entries.items()):
            where = f"entry point {name} = {value!r} of {group!r}"
            m = TARGET.match(value)
            if not m:
                continue  # another package's module: not the project's own reach
            target = m.group(1)
            if target not in tree.modules:
                out.append(f"{where}: there is no module {target}")
                continue
            if group not in readers:
                out.append(f"{where}: no module reads the group (Registry(..., group={group!r}))")
                continue
            reader, var = readers[group]
            rt = ranks.get(part(target), -1)
            if ranks.get(part(reader), -1) >= rt:
                continue
            # a plugin point: the target is above the registry; no layer below it may pick the name
            for mod, src in sorted(tree.modules.items()):
                if part(mod) is None or ranks.get(part(mod), -1) >= rt:
                    continue
                if (mod == reader or var in src) and _loads_whole_group(src, var):
                    out.append(f"{where}: {mod} ({part(mod)}) loads every name of the group, so it runs "
                               f"{target} ({part(target)}, above it)")
                line = _asks_for(src, name) if (mod == reader or var in src or reader in src) else None
                if line is not None:
                    out.append(f"{where}: {mod}:{line} ({part(mod)}) asks for {name!r}, which is "
                               f"{target} ({part(target)}, above it)")
    return out


# --- the project ----------------------------------------------------------------------------
def test_no_string_names_a_module_of_a_higher_layer():
    bad = upward_strings(Tree.read(ROOT))
    assert not bad, "\n".join(bad)


def test_no_entry_point_is_reached_from_a_lower_layer():
    bad = upward_entry_points(Tree.read(ROOT))
    assert not bad, "\n".join(bad)


def test_the_checks_see_the_projects_registrations():
    """They read what there is: the planners' and commands' registrations, the MuJoCo world."""
    tree = Tree.read(ROOT)
    found = {(m, t) for m, t, _, _ in named_targets(tree)}
    assert ("quarc.planners.registry", "quarc.planners.oracle") in found
    assert ("quarc.world.worlds", "quarc.world.symbolic") in found
    assert any(m == "quarc.apps.cli" and t.startswith("quarc.apps.") and "*" in t for m, t in found)
    assert _registries(tree)["quarc.worlds"] == ("quarc.world.worlds", "WORLDS")
    assert tree.pyproject["project"]["entry-points"]["quarc.worlds"]["mujoco"] == "quarc.robot.world:MujocoWorld"


# --- the checks find what the project once had ----------------------------------------------
PYPROJECT = """
[project.entry-points."quarc.worlds"]
mujoco = "quarc.robot.world:MujocoWorld"
{extra}
[[tool.importlinter.contracts]]
name = "layers"
type = "layers"
layers = ["quarc.apps | quarc.gym", "quarc.eval", "quarc.robot", "quarc.world", "quarc.tasks",
          "quarc.registry : quarc.errors"]
"""
BASE = {
    "quarc": "",
    "quarc.registry": '"""The registry.\n\n    REG.register("x", "quarc.apps.cli:main")\n"""\n',
    "quarc.tasks": "",
    "quarc.tasks.read": "def read(src):\n    return src\n",
    "quarc.world.worlds": 'WORLDS = Registry("world", group="quarc.worlds")\n'
                          'WORLDS.register("symbolic", "quarc.world.symbolic:SymbolicWorld")\n'
                          "def make_world(kind, task):\n    return WORLDS.create(kind, task)\n",
    "quarc.world.symbolic": "class SymbolicWorld: ...\n",
    "quarc.robot.world": "class MujocoWorld: ...\n",
    "quarc.eval.runner": 'from quarc.world.worlds import make_world\nSIM = "mujoco"\n'
                         'def run(t):\n    return make_world("mujoco", t)\n',
    "quarc.apps.cli": 'COMMANDS = Registry("command module", group="quarc.commands")\n'
                      'for n in ("tasks",):\n    COMMANDS.register(n, f"quarc.apps.{n}_commands:add_parsers")\n',
    "quarc.apps.tasks_commands": "def add_parsers(sub): ...\n",
    "quarc.apps.paraphrase": "def phrasings(task, k, seed): ...\n",
}


def _tree(extra_modules=None, extra_toml=""):
    mods = {k: textwrap.dedent(v) for k, v in {**BASE, **(extra_modules or {})}.items()}
    return Tree(mods, tomllib.loads(PYPROJECT.format(extra=extra_toml)))


def test_a_tree_without_upward_names_passes():
    """The MuJoCo world is found by its entry point, and asked for by the evaluation, above it."""
    tree = _tree()
    assert upward_strings(tree) == [] and upward_entry_points(tree) == []


def test_a_registration_of_a_higher_layers_module_fails():
    tree = _tree({"quarc.tasks.variants": 'VARIANTS = Registry("task variant", group="quarc.task_variants")\n'
                                          'VARIANTS.register("paraphrase", "quarc.apps.paraphrase:phrasings")\n'})
    assert upward_strings(tree) == ["quarc.tasks.variants:2 names 'quarc.apps.paraphrase:phrasings': tasks is below apps"]


def test_a_registration_of_a_missing_module_fails():
    tree = _tree({"quarc.apps.more": 'X.register("y", "quarc.apps.gone:f")\n'})
    assert upward_strings(tree) == ["quarc.apps.more:1 names 'quarc.apps.gone:f': there is no module quarc.apps.gone"]


def test_a_module_name_handed_to_import_module_counts():
    tree = _tree({"quarc.world.lazy": 'import importlib\nm = importlib.import_module("quarc.robot.world")\n'})
    assert upward_strings(tree) == ["quarc.world.lazy:2 names 'quarc.robot.world': world is below robot"]


def test_an_entry_point_that_a_lower_layer_loads_whole_fails():
    """Every task read ran the judge: the tasks layer loaded each name of quarc.task_checks."""
    reader = ('CHECKS = Registry("task check", group="quarc.task_checks")\n'
              "def checked(tasks):\n"
              "    checks = [CHECKS.load(n) for n in CHECKS.names()]\n"
              "    return [t for t in tasks if not any(c(t) for c in checks)]\n")
    tree = _tree({"quarc.tasks.sources": reader, "quarc.world.validity": "def reference_problem(t): ...\n"},
                 '[project.entry-points."quarc.task_checks"]\nreference = "quarc.world.validity:reference_problem"\n')
    assert upward_entry_points(tree) == [
        "entry point reference = 'quarc.world.validity:reference_problem' of 'quarc.task_checks': quarc.tasks.sources "
        "(tasks) loads every name of the group, so it runs quarc.world.validity (world, above it)"]


def test_a_lower_layer_asking_for_a_higher_plugin_by_name_fails():
    tree = _tree({"quarc.world.render": 'from quarc.world.worlds import make_world\n'
                                        'def picture(t):\n    return make_world("mujoco", t).render()\n'})
    assert upward_entry_points(tree) == [
        "entry point mujoco = 'quarc.robot.world:MujocoWorld' of 'quarc.worlds': quarc.world.render:3 (world) asks "
        "for 'mujoco', which is quarc.robot.world (robot, above it)"]


def test_an_entry_point_nobody_reads_or_of_no_module_fails():
    tree = _tree(extra_toml='[project.entry-points."quarc.nothing"]\nx = "quarc.world.symbolic:SymbolicWorld"\n'
                            '[project.entry-points."quarc.commands"]\ny = "quarc.apps.gone:add_parsers"\n')
    assert upward_entry_points(tree) == [
        "entry point y = 'quarc.apps.gone:add_parsers' of 'quarc.commands': there is no module quarc.apps.gone",
        "entry point x = 'quarc.world.symbolic:SymbolicWorld' of 'quarc.nothing': no module reads the group "
        "(Registry(..., group='quarc.nothing'))"]
