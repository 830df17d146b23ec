"""Reading tasks from a source: a suite name, a task file, or a folder of task files.

Suites are found by name in :data:`SUITES` (``quarc``, the built-in suite; plugins add theirs
through the ``quarc.suites`` entry-point group with a ``"module:load"`` whose
``load(seed) -> TaskSet``).

Two file formats are read: the original QuARC YAML (``category_key -> index -> task``) and the
project's own JSON suite format (written by ``quarc tasks generate``). A folder is every
``*.yaml``, ``*.yml`` and ``*.json`` file in it, in name order; a file in it that cannot be read
is recorded as invalid and the others are still read.
"""

from __future__ import annotations

import json
from importlib import resources
from pathlib import Path

import yaml

from quarc.errors import TaskFormatError, TaskSourceError, UnknownNameError
from quarc.registry import Registry
from quarc.tasks import v1
from quarc.tasks.model import Category, InvalidTask, Task, TaskSet

FORMAT = "quarc-tasks/1"
_EXTS = (".yaml", ".yml", ".json")

SUITES = Registry("task suite", group="quarc.suites")


def builtin_suite(seed: int = 0) -> TaskSet:
    """The built-in suite ``quarc`` (150 tasks, ``quarc/tasks/data/quarc.json``)."""
    text = resources.files("quarc.tasks").joinpath("data", "quarc.json").read_text("utf-8")
    tasks, invalid = parse_text(text, "suite:quarc", ".json", seed)
    return TaskSet(tasks, invalid, "suite:quarc")


SUITES.register("quarc", builtin_suite, description="the built-in suite: 150 generated tasks, 30 per category")


def load_tasks(src: str | Path, seed: int = 0) -> TaskSet:
    """Read every task of ``src``; invalid tasks are listed in ``TaskSet.invalid`` with a reason."""
    name = str(src)
    if name in SUITES:
        return SUITES.create(name, seed)
    path = Path(src)
    if not path.exists():
        if "/" not in name and "." not in name:
            raise UnknownNameError(SUITES.kind, name, SUITES.names())
        raise TaskSourceError(f"no such task file or folder: {path}")
    if path.is_dir():
        files = sorted(p for p in path.iterdir() if p.suffix.lower() in _EXTS and p.is_file())
        if not files:
            raise TaskSourceError(f"{path} holds no task files (*.yaml, *.yml, *.json)")
        tasks, invalid = [], []
        for f in files:
            try:
                t, i = read_file(f, seed)
            except TaskSourceError as e:
                invalid.append(InvalidTask(f.name, str(e), str(f)))
                continue
            tasks += t
            invalid += i
        _check_unique(tasks, invalid)
        return TaskSet(tasks, invalid, str(path))
    tasks, invalid = read_file(path, seed)
    _check_unique(tasks, invalid)
    return TaskSet(tasks, invalid, str(path))


def _check_unique(tasks: list[Task], invalid: list[InvalidTask]) -> None:
    seen: set[str] = set()
    for t in list(tasks):
        if t.id in seen:
            tasks.remove(t)
            invalid.append(InvalidTask(t.id, f"duplicate task id {t.id} (also in an earlier file); this copy is skipped", t.source))
        seen.add(t.id)


def read_file(path: Path, seed: int = 0) -> tuple[list[Task], list[InvalidTask]]:
    try:
        text = path.read_text("utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise TaskSourceError(f"cannot read {path}: {e}") from e
    return parse_text(text, str(path), path.suffix.lower(), seed)


def parse_text(text: str, source: str, suffix: str, seed: int = 0) -> tuple[list[Task], list[InvalidTask]]:
    try:
        doc = json.loads(text) if suffix == ".json" else yaml.safe_load(text)
    except (json.JSONDecodeError, yaml.YAMLError) as e:
        raise TaskSourceError(f"{source} is not valid {'JSON' if suffix == '.json' else 'YAML'}: {e}") from e
    if doc is None:
        raise TaskSourceError(f"{source} is empty")
    try:
        if isinstance(doc, dict) and "tasks" in doc and isinstance(doc["tasks"], list):
            return parse_suite(doc, source, seed)
        return v1.parse_document(doc, source, seed)
    except TaskFormatError as e:
        raise TaskSourceError(str(e)) from e


def parse_suite(doc: dict, source: str, seed: int = 0) -> tuple[list[Task], list[InvalidTask]]:
    """Read the project's JSON suite format."""
    fmt = doc.get("format", FORMAT)
    if fmt != FORMAT:
        raise TaskFormatError(f"{source}: unsupported format {fmt!r} (this version reads {FORMAT!r})")
    tasks, invalid = [], []
    for n, raw in enumerate(doc["tasks"], 1):
        tid = raw.get("id", f"task #{n}") if isinstance(raw, dict) else f"task #{n}"
        try:
            if not isinstance(raw, dict):
                raise TaskFormatError("the task is not an object")
            category = Category.parse(str(raw.get("category") or tid.split("/")[0]))
            containers = []
            for b in raw.get("bowls") or []:
                tops = b.get("toppings") or []
                containers.append({
                    "x": b.get("x"), "y": b.get("y"), "type": "bowl", "color": b.get("color"),
                    "colorcode": b.get("colorcode"),
                    "food": {
                        "type": None if b.get("tofu") else "ball",
                        "foodname": [t.get("name") for t in tops],
                        "colorcode": [t.get("colorcode") for t in tops],
                        "amount": sum(int(t.get("amount", 0)) for t in tops),
                    },
                })
            task = v1.parse_task(tid, category, {**raw, "containers": containers}, source, seed)
            tasks.append(task)
        except (TaskFormatError, UnknownNameError, TypeError, ValueError, AttributeError) as e:
            invalid.append(InvalidTask(tid, str(e), source))
    return tasks, invalid


def task_to_dict(t: Task) -> dict:
    return {
        "id": t.id,
        "category": t.category.key,
        "instruction": t.instruction,
        "answer": list(t.answer),
        "bowls": [
            {"color": b.color, "colorcode": b.colorcode, "x": round(b.x, 4), "y": round(b.y, 4), "tofu": b.tofu,
             "toppings": [{"name": tp.name, "colorcode": tp.colorcode, "amount": tp.amount} for tp in b.toppings]}
            for b in t.bowls
        ],
    }


def dump_suite(tasks, name: str, meta: dict | None = None) -> str:
    doc = {"format": FORMAT, "name": name, **(meta or {}), "tasks": [task_to_dict(t) for t in tasks]}
    return json.dumps(doc, indent=1) + "\n"
