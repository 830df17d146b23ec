"""The layers of README's "How it is built", checked on the source itself.

import-linter (``lint-imports``, run by ``make test``) checks the contract in pyproject.toml on
its import graph. These tests build the graph again from the AST, counting every ``import`` and
``from ... import`` anywhere in a module (inside functions too), so that no import hides from
the contract; they also check that ``import quarc`` and ``quarc --help`` stay cheap and that
imports inside functions say why they are there.
"""

from __future__ import annotations

import ast
import functools
import re
import subprocess
import sys
import tomllib
from collections import defaultdict
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "quarc"
CONTRACTS = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["importlinter"]["contracts"]
LAYERS_CONTRACT = next(c for c in CONTRACTS if c["type"] == "layers")

#: Bottom to top, as in the import-linter contract (which lists them top to bottom).
LAYERS = [[m.strip("() ").removeprefix("quarc.") for m in re.split(r"[|:]", layer)]
          for layer in reversed(LAYERS_CONTRACT["layers"])]
RANK = {part: i for i, layer in enumerate(LAYERS) for part in layer}
#: Modules of the package root that are no layer of their own.
OUTSIDE = {"quarc", "quarc.__main__"}
HEAVY = ("mujoco", "llama_cpp", "ray", "matplotlib", "openai", "numpy")


def module_name(path: Path) -> str:
    return ".".join(path.relative_to(ROOT).with_suffix("").parts).removesuffix(".__init__")


MODULES = {module_name(p): p for p in PACKAGE.rglob("*.py")}


def imports(path: Path) -> list[tuple[str, int]]:
    """Every quarc module ``path`` imports, at any depth of the AST, with the line."""
    name = module_name(path)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    out = []
    for node in ast.walk(ast.parse(path.read_text("utf-8"))):
        if isinstance(node, ast.Import):
            out += [(a.name, node.lineno) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            # ``from quarc.x import y`` imports the module quarc.x.y when there is one, else quarc.x
            out += [(f"{target}.{a.name}" if f"{target}.{a.name}" in MODULES else target, node.lineno)
                    for a in node.names]
    return [(m, line) for m, line in out if m == "quarc" or m.startswith("quarc.")]


def part(module: str) -> str:
    return module.split(".")[1] if module.count(".") else module


def _matches(pattern: str, module: str) -> bool:
    rx = "^" + re.escape(pattern).replace(r"\*\*", "[^ ]+").replace(r"\*", r"[^.]+") + "$"
    return re.match(rx, module) is not None


IGNORED = [tuple(s.strip() for s in rule.split("->")) for rule in LAYERS_CONTRACT.get("ignore_imports", [])]


@functools.cache
def edges():
    """(importer, imported module, line) for every import between two top-level parts."""
    out = []
    for name, path in MODULES.items():
        for target, line in imports(path):
            if target not in MODULES:  # the name of a function or class, not a module
                continue
            if name not in OUTSIDE and part(name) != part(target) and target not in OUTSIDE:
                out.append((name, target, line))
    return tuple(sorted(set(out)))


def known_exception(importer: str, target: str) -> bool:
    return any(_matches(a, importer) and _matches(b, target) for a, b in IGNORED)


def test_every_part_of_the_package_is_in_a_layer():
    parts = {part(m) for m in MODULES if m not in OUTSIDE}
    assert parts <= set(RANK), f"parts in no layer of pyproject.toml's contract: {sorted(parts - set(RANK))}"


def test_every_import_goes_down_the_layers_counting_imports_inside_functions():
    up = [f"{a}:{line} imports {b} ({part(a)} is below {part(b)})" for a, b, line in edges()
          if RANK[part(b)] > RANK[part(a)] and not known_exception(a, b)]
    assert not up, "\n".join(up)


def stale(rules) -> list[str]:
    """The rules ``(importer, imported)`` of ``ignore_imports`` that match no import of the package."""
    return [f"{a} -> {b}" for a, b in rules if not any(_matches(a, x) and _matches(b, y) for x, y, _ in edges())]


def test_the_known_exceptions_are_still_needed():
    """Each listed exception matches an import; one that no longer does must leave the list. The
    list is empty today: the check is tried on a rule that matches an import of the package and on
    one that matches none, so that it can fail when an exception outlives its import."""
    importer, imported, _ = edges()[0]
    assert stale([(importer, imported)]) == []
    assert stale([(importer.rpartition(".")[0] + ".*", imported)]) == []  # a pattern that matches it
    assert stale([(importer, "quarc.no_such_module")]) == [f"{importer} -> quarc.no_such_module"]
    assert not stale(IGNORED), f"remove from ignore_imports in pyproject.toml: {stale(IGNORED)}"


def test_no_cycle_between_the_top_level_parts():
    graph = defaultdict(set)
    for a, b, _ in edges():
        if not known_exception(a, b):
            graph[part(a)].add(part(b))
    seen, on_path, cycles = set(), [], []

    def visit(node):
        if node in on_path:
            cycles.append(on_path[on_path.index(node):] + [node])
            return
        if node in seen:
            return
        seen.add(node)
        on_path.append(node)
        for nxt in sorted(graph[node]):
            visit(nxt)
        on_path.pop()

    for node in sorted(graph):
        visit(node)
    assert not cycles, cycles


def test_models_know_nothing_of_tasks_worlds_or_the_simulator():
    bad = [f"{a}:{line} imports {b}" for a, b, line in edges()
           if part(a) == "models" and part(b) in ("tasks", "world", "sim", "skills", "robot")]
    assert not bad, bad


def test_a_lower_layer_finds_an_upper_one_only_by_name():
    """The world layer's registry holds no import of the simulator; MuJoCo is an entry point."""
    from importlib import metadata

    from quarc.world.worlds import WORLDS

    assert not [b for a, b, _ in edges() if part(a) == "world" and part(b) in ("sim", "skills", "robot")]
    assert "mujoco" in {ep.name for ep in metadata.entry_points(group="quarc.worlds")}
    assert {"symbolic", "mujoco"} <= set(WORLDS.names())


def test_the_mujoco_world_takes_the_runs_physics():
    pytest.importorskip("mujoco")
    from quarc.world.worlds import WORLDS

    assert "physics" in WORLDS.load("mujoco").run_settings


# --- heavy imports at the edge --------------------------------------------------------------
def _loaded_after(code: str) -> list[str]:
    probe = f"{code}\nimport sys; print(sorted(m for m in {HEAVY!r} if m in sys.modules))"
    p = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    return eval(p.stdout.strip().splitlines()[-1])  # noqa: S307 - our own list of names


def test_import_quarc_and_the_command_load_nothing_heavy():
    assert _loaded_after("import quarc") == []
    assert _loaded_after("import quarc.apps.cli") == []
    assert _loaded_after("from quarc.apps.cli import main\ntry:\n    main(['--help'])\nexcept SystemExit:\n    pass") == []


def test_every_module_outside_the_simulator_and_the_apps_loads_nothing_heavy():
    """Only the simulator, the skills and the applications may import something heavy at module level."""
    light = [m for m in MODULES if m not in OUTSIDE and part(m) in ("registry", "errors", "tasks", "world", "models",
                                                                    "planners", "suites", "eval")]
    assert _loaded_after("\n".join(f"import {m}" for m in sorted(light))) == []


def _function_imports(path: Path):
    lines = path.read_text("utf-8").splitlines()
    tree = ast.parse("\n".join(lines))
    for fn in ast.walk(tree):
        if isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)):
            for node in ast.walk(fn):
                if isinstance(node, (ast.Import, ast.ImportFrom)):
                    yield node, lines[node.end_lineno - 1]


def test_imports_inside_functions_say_why():
    """An import inside a function keeps something heavy or optional at the edge; its line says so."""
    silent = []
    for name, path in sorted(MODULES.items()):
        rel = str(path.relative_to(ROOT))
        for node, line in _function_imports(path):
            targets = [a.name for a in node.names] if isinstance(node, ast.Import) else [node.module or ""]
            if "#" not in line and not any(known_exception(name, t) for t in targets):
                silent.append(f"{rel}:{node.lineno}: {line.strip()}")
    assert not silent, "\n".join(silent)
