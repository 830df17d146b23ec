"""One run configuration: :class:`EvalConfig` declares every run option once (type, bounds,
default, identity), ``quarc eval``'s arguments are made from it, a worker gets it as it is, and a
run folder made before it was one model still reads and resumes."""

from __future__ import annotations

import argparse
import ast
import json
import pickle
import shutil
from pathlib import Path

import pytest

import quarc
from quarc.errors import QuarcError
from quarc.eval.runconfig import EvalConfig, check_config
from quarc.eval.results import read_results

ROOT = Path(quarc.__file__).parent
#: A run made by the code before the configuration was one model (ff5c590): its config.json, its
#: first three rows of eight and their traces (the command is in OLD_ARGV).
OLD_RUN = Path(__file__).parent / "golden" / "run-ff5c590"
OLD_ARGV = ["eval", "--tasks", "quarc", "--planner", "oracle", "--planner", "reference", "--task", "general_easy/1",
            "--task", "distance/1", "--seeds", "0", "1", "--sim", "symbolic", "--image-size", "none", "--cache", "off",
            "--quiet", "--faults", "scoop-empty=0.3"]


def _literal(node):
    try:
        return ast.literal_eval(node)
    except ValueError:
        return ...  # not a literal (a name, a call): written elsewhere


def literal_defaults(path: Path, names, only_function: str | None = None):
    """``(name, value, where)`` of every literal default in ``path`` given to a name of ``names``:
    keyword defaults of functions, fields of classes (``x: T = value``) and ``add_argument(...,
    default=value)`` (the name is its ``dest``, else its long flag). ``None`` is "not set", not a
    default. With ``only_function``, only inside that function."""
    tree = ast.parse(path.read_text("utf-8"))
    if only_function is not None:
        tree = next(n for n in ast.walk(tree) if isinstance(n, ast.FunctionDef) and n.name == only_function)
    out = []
    for node in ast.walk(tree):
        pairs = []
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            a = node.args
            pos = a.posonlyargs + a.args
            pairs += list(zip([x.arg for x in pos[len(pos) - len(a.defaults):]], a.defaults))
            pairs += [(x.arg, d) for x, d in zip(a.kwonlyargs, a.kw_defaults) if d is not None]
        elif isinstance(node, ast.ClassDef):
            pairs += [(st.target.id, st.value) for st in node.body if isinstance(st, ast.AnnAssign)
                      and isinstance(st.target, ast.Name) and st.value is not None]
        elif isinstance(node, ast.Call) and getattr(node.func, "attr", "") == "add_argument":
            kws = {k.arg: k.value for k in node.keywords}
            flags = [_literal(x) for x in node.args]
            name = _literal(kws["dest"]) if "dest" in kws else next(
                (f[2:].replace("-", "_") for f in flags if isinstance(f, str) and f.startswith("--")), None)
            if "default" in kws:
                pairs.append((name, kws["default"]))
        for name, value in pairs:
            v = _literal(value)
            if name in names and v is not ... and v is not None:
                out.append((name, v, f"{path.relative_to(ROOT.parent)}:{value.lineno}"))
    return out


def test_a_run_options_default_is_written_in_one_place():
    """The run configuration and the layers it takes its defaults from (the evaluation, the
    planners, ``quarc eval``'s parser) write each run option's default once: the same value for the
    same name twice is a copy that can drift (``max_replans`` was written in five files)."""
    names = set(EvalConfig.model_fields)
    found = []
    for folder in ("eval", "planners"):
        for p in sorted((ROOT / folder).rglob("*.py")):
            found += literal_defaults(p, names)
    found += literal_defaults(ROOT / "apps" / "eval_commands.py", names, only_function="add_eval_parser")
    places: dict = {}
    for name, value, where in found:
        places.setdefault((name, repr(value)), []).append(where)
    copies = {k: v for k, v in places.items() if len(v) > 1}
    assert not copies, copies
    # the planners' settings are the planners' (one place in that layer), not the run's
    for name in ("temperature", "max_replans", "samples"):
        assert not [w for n, _, w in found if n == name and w.startswith("quarc/eval/")], name


def test_the_scan_finds_a_copied_default(tmp_path):
    """The scan above sees the three ways a default is written (so that the test can fail)."""
    p = ROOT / "eval" / "_scan_probe_.py"
    try:
        p.write_text("def f(max_replans=5): ...\nclass A:\n    samples: int = 5\n"
                     "def g(e):\n    e.add_argument('--workers', default=1)\n    e.add_argument('--x', dest='sim', default='mujoco')\n")
        got = {(n, v) for n, v, _ in literal_defaults(p, set(EvalConfig.model_fields))}
    finally:
        p.unlink()
    assert got == {("max_replans", 5), ("samples", 5), ("workers", 1), ("sim", "mujoco")}


def _eval_parser():
    from quarc.apps.cli import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return parser, sub.choices["eval"]


def test_the_eval_parser_is_made_from_the_model():
    from quarc.apps.eval_commands import _choices, config_from_args
    from quarc.models.cache import default_cache_path
    from quarc.world.worlds import WORLDS

    parser, e = _eval_parser()
    run_options = [a for a in e._actions if a.dest in EvalConfig.model_fields]
    # its own run options record nothing unless given: the model's default applies (one place)
    shared = {"model", "base_url", "cache", "cache_path", "faults", "perturb"}  # quarc models/play take them too
    for a in run_options:
        if a.dest in shared:
            continue
        assert a.default is argparse.SUPPRESS, a.dest
        known = WORLDS.names() if a.dest == "sim" else _choices(a.dest)
        if known and a.dest not in ("constrain", "knowledge"):
            assert list(a.choices) == list(known), a.dest
    assert e._option_string_actions["--cache"].default == EvalConfig.default("cache")
    assert list(e._option_string_actions["--cache"].choices) == _choices("cache")
    # every field is set by an argument or by config_from_args (the model's options, --quiet), but the
    # step budget, the benchmark's own (reference + extra_steps), which no command line changes
    by_args = {a.dest for a in run_options} | {"model_options", "progress", "extra_steps"}
    assert by_args == set(EvalConfig.model_fields)
    # no argument given: the model's defaults, and nothing "given" but what the command line always says
    c = config_from_args(parser.parse_args(["eval"]))
    assert c.record() == EvalConfig(cache_path=str(default_cache_path())).record()
    assert not any(c.given(k) for k in ("max_replans", "samples", "temperature", "max_tokens", "workers", "sim"))
    c = config_from_args(parser.parse_args(["eval", "--max-replans", "5", "--constrain", "off", "--knowledge", "auto"]))
    assert c.given("max_replans") and c.constrain is False and not c.given("knowledge")


def test_an_option_given_at_its_default_value_is_still_given(tmp_path):
    """"Was it given" is the model's set fields, not a comparison with a copied default."""
    base = dict(tasks="quarc", planners=["oracle"], sim="symbolic", image_size=None, out=str(tmp_path), cache="off")
    check_config(EvalConfig(**base))
    for name, value in (("max_replans", EvalConfig.default("max_replans")), ("samples", EvalConfig.default("samples")),
                        ("temperature", EvalConfig.default("temperature"))):
        with pytest.raises(QuarcError, match=f"--{name.replace('_', '-')} acts on no planner of this run"):
            check_config(EvalConfig(**base, **{name: value}))
    check_config(EvalConfig(**{**base, "planners": ["cot-sc-sa"], "model": "scripted:DONE"},
                            max_replans=EvalConfig.default("max_replans")))


def test_identity_is_marked_on_the_fields():
    assert set(EvalConfig.identity_fields()) == {
        "tasks", "planners", "model", "base_url", "categories", "task_ids", "limit", "seeds", "sim", "physics",
        "temperature", "max_tokens", "constrain", "knowledge", "max_replans", "samples", "extra_steps", "image_size",
        "model_options", "faults", "perturb", "paraphrases", "jitter", "variant_seed", "preset"}
    a, b = EvalConfig(workers=1, out="a"), EvalConfig(workers=4, out="b", progress=False)
    assert a.identity() == b.identity()  # how a run is run is not which episodes it holds
    assert EvalConfig(seeds=[0, 1]).identity() != a.identity()


def test_bad_values_are_one_line_when_the_config_is_made():
    for kw, needle in ((dict(workers=0), "workers"), (dict(sim="symbolc"), "did you mean 'symbolic'"),
                       (dict(seeds=[1, 1]), "1 is given twice"), (dict(tmeperature=0.5), "did you mean 'temperature'"),
                       (dict(physics="fats"), "did you mean 'fast'"), (dict(temperature=3.0), "temperature")):
        with pytest.raises(QuarcError) as e:
            EvalConfig(**kw)
        assert needle in str(e.value) and "\n" not in str(e.value), (kw, str(e.value))


def test_a_worker_gets_the_config_as_is():
    c = EvalConfig(planners=["oracle"], max_replans=2, image_size=[32, 16])
    back = pickle.loads(pickle.dumps(c))
    assert back == c and back.model_fields_set == c.model_fields_set and back.image_size == (32, 16)


def test_a_run_folder_made_before_reads_resumes_and_records_the_same_config(tmp_path, capsys):
    from quarc.apps.cli import main
    from quarc.eval.runconfig import read_run_record

    old = tmp_path / "old"
    shutil.copytree(OLD_RUN, old)
    rec, cfg = read_run_record(old)
    assert cfg.planners == ["oracle", "reference"] and cfg.faults == {"scoop-empty": 0.3} and len(read_results(
        old / "results.jsonl")) == 3
    assert main([*OLD_ARGV, "--out", str(old), "--resume"]) == 0
    assert len(read_results(old / "results.jsonl")) == rec.episodes == 8
    # a new run of the same command records the configuration the old code recorded
    new = tmp_path / "new"
    assert main([*OLD_ARGV, "--out", str(new)]) == 0
    capsys.readouterr()
    was = json.loads((OLD_RUN / "config.json").read_text())
    now = json.loads((new / "config.json").read_text())
    assert list(now["config"]) == list(was["config"])  # the same keys, in the same order
    assert {**now["config"], "out": None} == {**was["config"], "out": None}
    assert now["suite"] == was["suite"] and now["episodes"] == was["episodes"] and now["format"] == was["format"]
    # and a resume with other settings is still refused by the marked fields
    assert main([*OLD_ARGV, "--out", str(new), "--resume", "--seeds", "0"]) == 2
    assert "other settings (seeds)" in capsys.readouterr().err
