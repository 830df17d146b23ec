"""Reading tasks from a source: a suite name, a task file, or a folder of task files.

Suites are found by name in :data:`SUITES` (``quarc``, the built-in suite; plugins add theirs
through the ``quarc.suites`` entry-point group with a ``"module:load"`` whose
``load(seed) -> TaskSet``).

Two file formats are read: the original QuARC YAML (``category_key -> index -> task``) and the
project's own JSON suite format (written by ``quarc tasks generate``). A folder is every
``*.yaml``, ``*.yml`` and ``*.json`` file in it, in name order; a file in it that cannot be read
is recorded as invalid and the others are still read.

Nothing is dropped without a word: a key given twice in one file refuses the file (YAML and JSON
would silently keep the last one); a task id defined twice (in one suite or in two files of a
folder) makes every copy invalid, each naming the others.

Reading needs no world: :func:`read_tasks` does not ask whether a task's reference passes the
judge. :func:`quarc.suites.load_tasks` (a layer above) reads through it and checks every task
with the judge; whatever runs or shows tasks loads them so.
"""

from __future__ import annotations

import json
from dataclasses import replace
from importlib import resources
from pathlib import Path

import yaml
from pydantic import ValidationError

from quarc.errors import TaskFormatError, TaskSourceError, UnknownNameError
from quarc.registry import Registry
from quarc.strict import one_line
from quarc.tasks import fetched, v1
from quarc.tasks.bounded import TooLarge, bounded_loader, load_strict_json, load_yaml, read_text
from quarc.tasks.colors import DEFAULT_COLORCODES, normalise_container_color
from quarc.tasks.model import Bowl, Category, InvalidTask, Task, TaskSet, Topping
from quarc.tasks.schema import SuiteDoc, SuiteTask

FORMAT = "quarc-tasks/1"
_EXTS = (".yaml", ".yml", ".json")
SUITES = Registry("task suite", group="quarc.suites")


def _data_suite(name: str, seed: int, file: str | None = None) -> TaskSet:
    text = resources.files("quarc.tasks").joinpath("data", file or f"{name}.json").read_text("utf-8")
    tasks, invalid = parse_text(text, f"suite:{name}", ".json", seed)
    return _finish(tasks, invalid, f"suite:{name}", suite_version(text))


def builtin_suite(seed: int = 0) -> TaskSet:
    """The built-in suite ``quarc`` (150 tasks, ``quarc/tasks/data/quarc.json``)."""
    return _data_suite("quarc", seed)


def plus_suite(seed: int = 0) -> TaskSet:
    """The built-in compositional tier ``quarc-plus`` (``quarc/tasks/data/quarc-plus.json``): every
    task combines two or more constraints and is tagged with them (``Task.constraints``)."""
    return _data_suite("quarc-plus", seed)


def _old_version(name: str, version: int):
    def load(seed: int = 0) -> TaskSet:
        return _data_suite(f"{name}@{version}", seed, f"{name}-v{version}.json")
    return load


SUITES.register("quarc", builtin_suite, description="the built-in suite: 150 generated tasks, 30 per category")
SUITES.register("quarc-plus", plus_suite,
                description="the compositional tier: 150 generated tasks, 30 per category, each combining "
                            "two or more constraints")
#: Earlier versions of the built-in suites, kept to reproduce runs made on them (README's changelogs).
SUITES.register("quarc@2", _old_version("quarc", 2), description="the built-in suite as version 2 (superseded)")
SUITES.register("quarc-plus@1", _old_version("quarc-plus", 1),
                description="the compositional tier as version 1 (superseded: amounts the image does not show)")


def fetched_v1(seed: int = 0) -> TaskSet:
    """The original QuARC v1 files, as ``quarc tasks fetch quarc-v1`` left them (each checked
    against its digest on every read: :mod:`quarc.tasks.fetched`)."""
    ts = read_tasks(fetched.verified_folder(fetched.QUARC_V1), seed)
    return TaskSet(ts.tasks, ts.invalid, f"suite:{fetched.QUARC_V1.name}", fetched.QUARC_V1.commit)


SUITES.register(fetched.QUARC_V1.name, fetched_v1,
                description="the original QuARC v1 files (150 tasks, GPL-3.0, not shipped): quarc tasks fetch quarc-v1")


def read_tasks(src: str | Path, seed: int = 0) -> TaskSet:
    """Read every task of ``src``; the tasks that cannot be read are listed in ``TaskSet.invalid``
    with a reason (the judge's check of the others is :func:`quarc.suites.load_tasks`)."""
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
        return _finish(tasks, invalid, str(path), None)
    tasks, invalid = read_file(path, seed)
    return _finish(tasks, invalid, str(path), None)


def _finish(tasks: list[Task], invalid: list[InvalidTask], source: str, version) -> TaskSet:
    tasks, invalid = _unique(tasks, invalid)
    return TaskSet(tasks, invalid, source, version)


def _unique(tasks: list[Task], invalid: list[InvalidTask]) -> tuple[list[Task], list[InvalidTask]]:
    """Every copy of an id defined more than once becomes invalid, naming where the others are."""
    where: dict[str, list[str]] = {}
    for t in tasks:
        where.setdefault(t.id, []).append(t.source)
    for i in invalid:
        if "/" in i.id:  # a task id (not a file or a category key)
            where.setdefault(i.id, []).append(i.source)
    dup = {k for k, v in where.items() if len(v) > 1}
    if not dup:
        return tasks, invalid

    def reason(tid: str) -> str:
        places = ", ".join(dict.fromkeys(where[tid]))
        return (f"task id {tid} is defined {len(where[tid])} times ({places}); no copy is used: "
                "give each task its own id")

    out_invalid = [InvalidTask(i.id, f"{reason(i.id)} [this copy: {i.error}]", i.source) if i.id in dup else i
                   for i in invalid]
    out_invalid += [InvalidTask(t.id, reason(t.id), t.source) for t in tasks if t.id in dup]
    return [t for t in tasks if t.id not in dup], out_invalid


def suite_version(text: str):
    try:
        doc = json.loads(text)
    except json.JSONDecodeError:
        return None
    return doc.get("version") if isinstance(doc, dict) else None


def read_file(path: Path, seed: int = 0) -> tuple[list[Task], list[InvalidTask]]:
    try:
        text = read_text(path)
    except TooLarge as e:
        raise TaskSourceError(str(e)) from None
    except (OSError, UnicodeDecodeError) as e:
        raise TaskSourceError(f"cannot read {path}: {e}") from e
    return parse_text(text, str(path), path.suffix.lower(), seed)


@bounded_loader
class _UniqueKeyLoader(getattr(yaml, "CSafeLoader", yaml.SafeLoader)):
    """PyYAML's safe loader (libyaml's when present), refusing a mapping that names a key twice
    (YAML forbids it; PyYAML would keep the last)."""

    def construct_mapping(self, node, deep=False):
        seen: dict = {}
        for key_node, _ in node.value:
            if key_node.tag == "tag:yaml.org,2002:merge":
                continue  # ``<<: *defaults``: merged keys may be overridden by the mapping's own (YAML merge)
            key = self.construct_object(key_node, deep=deep)
            try:
                hash(key)
            except TypeError:
                continue  # the base class reports unhashable keys
            if key in seen:
                raise yaml.constructor.ConstructorError(
                    None, None, f"the key {key!r} is given twice (first at line {seen[key] + 1}, again at line "
                                f"{key_node.start_mark.line + 1}); only one can be meant", key_node.start_mark)
            seen[key] = key_node.start_mark.line
        return super().construct_mapping(node, deep=deep)


def parse_text(text: str, source: str, suffix: str, seed: int = 0) -> tuple[list[Task], list[InvalidTask]]:
    kind = "JSON" if suffix == ".json" else "YAML"
    text = text.removeprefix("\ufeff")  # a byte order mark may open a UTF-8 file (RFC 8259, YAML 1.2)
    try:
        if suffix == ".json":
            doc = load_strict_json(text)
        else:
            doc = load_yaml(text, _UniqueKeyLoader)  # a SafeLoader subclass, measured before it is built
    except (ValueError, yaml.YAMLError, RecursionError) as e:
        raise TaskSourceError(f"{source} is not valid {kind}: {_first_line(e)}") from None
    if doc is None:
        raise TaskSourceError(f"{source} is empty")
    try:
        if isinstance(doc, dict) and ("tasks" in doc or "format" in doc):
            return parse_suite(doc, source, seed)
        return v1.parse_document(doc, source, seed)
    except TaskFormatError as e:
        raise TaskSourceError(str(e)) from e


def _first_line(e: Exception) -> str:
    text = " ".join(str(e).split())
    return text[:300]


def parse_suite(doc: dict, source: str, seed: int = 0) -> tuple[list[Task], list[InvalidTask]]:
    """Read the project's JSON suite format (:class:`quarc.tasks.schema.SuiteDoc`)."""
    fmt = doc.get("format", FORMAT)
    if fmt != FORMAT:
        raise TaskFormatError(f"{source}: unsupported format {fmt!r} (this version reads {FORMAT!r})")
    try:
        head = SuiteDoc.model_validate(doc)
    except ValidationError as e:
        raise TaskFormatError(one_line(e, source)) from None
    tasks, invalid = [], []
    knowledge = head.knowledge.items() if head.knowledge else ()
    for n, raw in enumerate(head.tasks, 1):
        tid = raw.get("id") if isinstance(raw, dict) and isinstance(raw.get("id"), str) else f"task #{n}"
        try:
            tasks.append(replace(_suite_task(raw, tid, source, seed), knowledge=knowledge))
        except TaskFormatError as e:
            invalid.append(InvalidTask(tid, str(e), source))
    return tasks, invalid


def _suite_task(raw, tid: str, source: str, seed: int) -> Task:
    if not isinstance(raw, dict):
        raise TaskFormatError("the task is not an object")
    try:
        spec = SuiteTask.model_validate(raw)
    except ValidationError as e:
        raise TaskFormatError(one_line(e)) from None
    key, sep, index = spec.id.partition("/")
    if not sep or not index:
        raise TaskFormatError(f"task id {spec.id!r} should be <category key>/<number>, e.g. obstacles/3")
    try:
        category = Category.parse(key)
    except UnknownNameError as e:
        raise TaskFormatError(f"task id {spec.id!r}: {e}") from None
    if category.key != key:
        raise TaskFormatError(f"task id {spec.id!r} should start with the category key {category.key!r}")
    if spec.category is not None and spec.category != category.key:
        raise TaskFormatError(f"its category {spec.category!r} is not the one its id names ({category.key!r})")
    if not spec.instruction.strip():
        raise TaskFormatError("the task has no instruction")
    if not spec.bowls:
        raise TaskFormatError("the task has no bowls")
    notes: list[str] = []
    bowls = []
    for b in spec.bowls:
        color, note = normalise_container_color(b.color)
        if note:
            notes.append(note)
        tops = tuple(Topping(t.name, t.colorcode, t.amount) for t in b.toppings)
        bowls.append(Bowl(color, b.colorcode or DEFAULT_COLORCODES.get(color, "grey"), b.x, b.y, tofu=b.tofu,
                          toppings=tops))
    v1.check_bowls(bowls)
    answer = v1.normalise_answer(spec.answer, [b.color for b in bowls], notes)
    return Task(id=spec.id, category=category, instruction=spec.instruction.strip(), answer=answer,
                bowls=tuple(bowls), tool=tuple(spec.tool or ["spoon"]), source=source, notes=tuple(notes),
                constraints=tuple(spec.constraints or ()))


def task_to_dict(t: Task) -> dict:
    """The suite-format object of ``t``; ``constraints`` only when the task carries some (the
    ``quarc`` suite's objects stay as they were)."""
    d = {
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
    if t.constraints:
        d["constraints"] = list(t.constraints)
    return d


def dump_suite(tasks, name: str, meta: dict | None = None) -> str:
    doc = {"format": FORMAT, "name": name, **(meta or {}), "tasks": [task_to_dict(t) for t in tasks]}
    return json.dumps(doc, indent=1) + "\n"
