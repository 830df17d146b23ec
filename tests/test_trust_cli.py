"""The command line as a matrix: every bad option or path is refused with one line and a non-zero
exit, never a traceback and never a value read as something else; plan files likewise."""

from __future__ import annotations

import json

import pytest

from quarc.apps.cli import main

EVAL = ["eval", "--sim", "symbolic", "--image-size", "none", "--planner", "oracle", "--cache", "off", "--quiet",
        "--limit", "1"]


def _run(argv, capsys) -> tuple[int, str]:
    try:
        rc = main(argv)
    except SystemExit as e:  # argparse
        rc = e.code
    err = capsys.readouterr().err
    return rc, err


def _one_line(err: str) -> str:
    lines = [x for x in err.splitlines() if x.strip()]
    assert len(lines) == 1, err
    assert "Traceback" not in err
    return lines[0]


BAD = [
    ("workers negative", [*EVAL, "--workers", "-1"], "--workers"),
    ("workers zero", [*EVAL, "--workers", "0"], ">= 1"),
    ("samples zero", [*EVAL, "--samples", "0"], "--samples"),
    ("temperature negative", [*EVAL, "--temperature", "-5"], "temperature from 0 to 2"),
    ("temperature NaN", [*EVAL, "--temperature", "nan"], "temperature"),
    ("max replans negative", [*EVAL, "--max-replans", "-1"], "--max-replans"),
    ("limit zero", [*EVAL, "--limit", "0"], "--limit"),
    ("max tokens zero", [*EVAL, "--max-tokens", "0"], "--max-tokens"),
    ("image size 0x0", [*EVAL, "--image-size", "0x0"], "each side"),
    ("image size 12xfoo", [*EVAL, "--image-size", "12xfoo"], "WIDTHxHEIGHT"),
    ("seed negative", [*EVAL, "--seeds", "-1"], "--seeds"),
    ("seed given twice", [*EVAL, "--seeds", "1", "1"], "1 is given twice"),
    ("planner given twice", [*EVAL, "--planner", "oracle"], "'oracle' is given twice"),
    ("planner misspelt", ["eval", "--sim", "symbolic", "--planner", "orcale"], "did you mean 'oracle'"),
    ("retry errors without resume", [*EVAL, "--retry-errors"], "--retry-errors only acts with --resume"),
    ("video in the symbolic world", [*EVAL, "--video"], "--video records MuJoCo episodes"),
    ("physics in the symbolic world", [*EVAL, "--physics", "full"], "MuJoCo setting"),
    ("ray address without ray", [*EVAL, "--ray-address", "auto"], "--ray-address only acts"),
    ("max replans without cot-sc-sa", [*EVAL, "--max-replans", "2"], "--max-replans acts on no planner of this run"),
    ("samples without sc-sample", [*EVAL, "--samples", "3"], "--samples acts on no planner of this run"),
    ("knowledge without a model planner", [*EVAL, "--knowledge", "on"], "--knowledge acts on no planner of this run"),
    ("knowledge misspelt", [*EVAL, "--knowledge", "yes"], "invalid choice"),
    ("model option on model-free planners", [*EVAL, "--model-option", "vision=false"], "use no model"),
    ("task id misspelt", [*EVAL, "--task", "obstacles/1", "--task", "obstacle/1"], "did you mean 'obstacles/1'"),
    ("category misspelt", [*EVAL, "--categories", "obstacle"], "did you mean"),
    ("timeout for the embedded model", [*EVAL[:-2], "--planner", "cot", "--model", "local", "--timeout", "5"],
     "only act on OpenAI-compatible servers"),
    ("cache path without a cache", [*EVAL, "--cache-path", "x.sqlite"], "--cache-path only acts"),
    # the model's options are checked before the first episode, not found wrong in every episode
    ("model option misspelt", [*EVAL, "--planner", "cot", "--model", "scripted:DONE", "--model-option", "vison=false"],
     "did you mean 'vision'"),
    ("model option not a boolean", [*EVAL, "--planner", "cot", "--model", "scripted:DONE", "--model-option",
                                    "vision=maybe"], "vision"),
    ("model option of another backend", [*EVAL, "--planner", "cot", "--model", "local", "--model-option", "timeout=5"],
     "unknown option 'timeout'"),
    ("server option misspelt", [*EVAL, "--planner", "cot", "--model", "m", "--base-url", "http://127.0.0.1:9/v1",
                                "--model-option", "max_retires=1"], "did you mean 'max_retries'"),
    ("model backend misspelt", [*EVAL, "--planner", "cot", "--model", "lcoal"], "did you mean 'local'"),
    ("per-category negative", ["tasks", "generate", "--per-category", "-3", "--out", "-"], "--per-category"),
    ("seed not a number", ["tasks", "list", "--seed", "x"], "--seed"),
    ("render width zero", ["render", "--task", "general_easy/1", "--out", "x.png", "--width", "0"], "--width"),
    # a choice argparse knows: the closest is named too
    ("world misspelt", ["eval", "--planner", "oracle", "--sim", "symbolc"], "did you mean 'symbolic'"),
    ("command misspelt", ["evl", "--planner", "oracle"], "did you mean 'eval'"),
    ("physics misspelt", [*EVAL, "--physics", "fats"], "did you mean 'fast'"),
]


@pytest.mark.parametrize("name, argv, fragment", BAD, ids=[b[0] for b in BAD])
def test_bad_options_are_one_line_and_a_non_zero_exit(tmp_path, capsys, name, argv, fragment):
    argv = [*argv, "--out", str(tmp_path / "run")] if argv[0] == "eval" else argv
    rc, err = _run(argv, capsys)
    assert rc == 2
    assert fragment in _one_line(err)
    assert not (tmp_path / "run").exists()  # nothing was written


def test_output_paths_that_cannot_be_written(tmp_path, capsys):
    f = tmp_path / "a_file"
    f.write_text("mine")
    cases = [
        ([*EVAL, "--out", str(f)], "is a file"),
        ([*EVAL, "--out", str(f / "sub")], "is a file, not a folder"),
        ([*EVAL, "--out", "/proc/quarc-cannot-write/run"], "cannot"),
        (["replay", "--sim", "symbolic", "--json", str(tmp_path)], "is a folder"),
        (["replay", "--sim", "symbolic", "--json", str(f / "x.jsonl")], "is a file, not a folder"),
        (["tasks", "generate", "--per-category", "1", "--out", str(tmp_path)], "is a folder"),
    ]
    for argv, fragment in cases:
        rc, err = _run(argv, capsys)
        assert rc == 2 and fragment in _one_line(err), (argv, err)
    assert f.read_text() == "mine"


def test_model_options_are_checked_by_the_backend(capsys):
    for opt, fragment in (("vison=false", "did you mean 'vision'"), ("vision=maybe", "vision"),
                          ("timeout=-1", "timeout"), ("max_retries=lots", "max_retries"),
                          ("json_schema_style=xml", "json_schema_style")):
        rc, err = _run(["models", "check", "--model", "m", "--base-url", "http://127.0.0.1:9/v1",
                        "--model-option", opt], capsys)
        assert rc == 2 and fragment in _one_line(err), (opt, err)
    rc, err = _run(["models", "check", "--model", "local", "--model-option", "n_ctx=12"], capsys)
    assert rc == 2 and "n_ctx" in _one_line(err)


def test_planner_options_are_checked(capsys):
    from quarc.errors import QuarcError
    from quarc.planners import create

    with pytest.raises(QuarcError, match="unknown option 'max_replans'"):
        create("cot", model=object(), max_replans=2)
    with pytest.raises(QuarcError, match="did you mean 'max_replans'"):
        create("cot-sc-sa", model=object(), max_replan=2)
    with pytest.raises(QuarcError, match="temperature"):
        create("naive-llm", model=object(), temperature=-5)
    with pytest.raises(QuarcError, match="samples"):
        create("sc-sample", model=object(), samples=0)
    with pytest.raises(QuarcError, match="on_replan_exhausted"):
        create("cot-sc-sa", model=object(), on_replan_exhausted="retry")
    with pytest.raises(QuarcError, match="unknown option 'plan'"):
        create("reference", plan=["DONE"])
    rc, err = _run(["models", "try", "--model", "scripted:Output: DONE", "--planner", "cot", "--max-replans", "2"],
                   capsys)
    assert rc == 2 and "unknown option 'max_replans'" in _one_line(err)


# --- plan files -------------------------------------------------------------------------------------
GOOD = {"task": "general_easy/1", "plan": ["grasp_spoon", "DONE"]}
PLAN_FILES = [
    ("valid", [GOOD], "judged", ""),
    ("annotated", [{**GOOD, "mutation": "x", "label": "y", "note": "z", "comment": "c", "meta": {"k": 1}}], "judged", ""),
    ("loose spellings", [{"task": "general_easy/1", "plan": ["Grasp spoon", "move to purpel bowl", "DONE"]}],
     "repaired", "(typo)"),
    ("no DONE", [{"task": "general_easy/1", "plan": ["grasp_spoon"]}], "repaired", "does not end with DONE"),
    ("steps after DONE", [{"task": "general_easy/1", "plan": ["DONE", "scoop"]}], "repaired", "after DONE"),
    ("unknown task", [{"task": "general_easy/99", "plan": ["DONE"]}], "invalid row", "no task"),
    ("task id misspelt", [{"task": "general_eazy/1", "plan": ["DONE"]}], "invalid row", "did you mean 'general_easy/1'"),
    ("not JSON", ["{task: x}"], "refused", "not a JSON object"),
    ("not an object", [[1, 2]], "refused", "must be a JSON object"),
    ("task missing", [{"plan": ["DONE"]}], "refused", '"task"'),
    ("plan a string", [{"task": "general_easy/1", "plan": "DONE"}], "refused", "list of skill names"),
    ("plan key misspelt", [{"task": "general_easy/1", "plna": ["DONE"], "plan": ["DONE"]}], "refused",
     "did you mean 'plan'"),
    ("key given twice", ['{"task": "general_easy/1", "plan": ["DONE"], "plan": []}'], "refused", "given twice"),
    ("NaN", ['{"task": "general_easy/1", "plan": ["DONE"], "meta": {"x": NaN}}'], "refused", "not a number"),
    ("20 MB skill", [{"task": "general_easy/1", "plan": ["x" * 20_000_000]}], "refused", "characters long"),
    ("a step too long", [{"task": "general_easy/1", "plan": ["s" * 5000]}], "refused", "at most 2000"),
    ("too many steps", [{"task": "general_easy/1", "plan": ["scoop"] * 5000}], "refused", "at most 1000"),
]


@pytest.mark.parametrize("name, lines, verdict, fragment", PLAN_FILES, ids=[p[0] for p in PLAN_FILES])
def test_plan_file(tmp_path, capsys, name, lines, verdict, fragment):
    p = tmp_path / "plans.jsonl"
    p.write_text("".join((x if isinstance(x, str) else json.dumps(x)) + "\n" for x in lines))
    out = tmp_path / "r.jsonl"
    rc, err = _run(["replay", "--sim", "symbolic", "--plans", str(p), "--json", str(out)], capsys)
    if verdict == "refused":
        assert rc == 2 and fragment in _one_line(err) and f"{p}:1" in err
        return
    assert rc == 0
    (row,) = [json.loads(x) for x in out.read_text().splitlines()]
    if verdict == "invalid row":
        assert row["invalid"] and fragment in row["error"]
    else:
        assert "success" in row and (verdict == "judged" or any(fragment in n for n in row["notes"]))


def test_replay_task_filter_names_real_tasks(capsys):
    rc, err = _run(["replay", "--sim", "symbolic", "--task", "general_easy/1", "--task", "general_eazy/2"], capsys)
    assert rc == 2 and "did you mean 'general_easy/2'" in _one_line(err)


def test_play_takes_faults_and_perturbations_as_eval_does(capsys, monkeypatch, tmp_path):
    from quarc.apps.web import commands

    for opt, fragment in ((["--faults", "scoop-emty"], "did you mean 'scoop-empty'"),
                          (["--perturb", "miss-bowl=2"], "P must be from 0 to 1")):
        rc, err = _run(["play", "--task", "general_easy/1", "--sim", "symbolic", *opt], capsys)
        assert rc == 2 and fragment in _one_line(err), (opt, err)
    got = {}
    monkeypatch.setattr(commands, "serve_eval", lambda cfg, *a, **k: got.setdefault("cfg", cfg) and 0)
    assert main(["play", "--task", "general_easy/1", "--sim", "symbolic", "--out", str(tmp_path / "p"),
                 "--faults", "scoop-empty=0.5", "grasp-slip", "--perturb", "miss-bowl"]) == 0
    cfg = got["cfg"]
    assert cfg.faults["scoop-empty"] == 0.5 and set(cfg.faults) == {"scoop-empty", "grasp-slip"}
    assert set(cfg.perturb) == {"miss-bowl"} and cfg.planners == ["human"]
