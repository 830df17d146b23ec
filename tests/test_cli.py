"""The command line, in process and as the installed ``quarc`` command."""

import json
import shutil
import subprocess
import sys

import pytest

from quarc.apps.cli import main


def rows(text):
    return [json.loads(line) for line in text.splitlines() if line.strip()]


def test_replay_reference_on_v1(v1_path, capsys):
    assert main(["replay", "--tasks", str(v1_path), "--plans", "reference", "--sim", "symbolic", "--json", "-"]) == 0
    out = rows(capsys.readouterr().out)
    assert len(out) == 150
    invalid = [r for r in out if r.get("invalid")]
    assert [r["task"] for r in invalid] == ["general_easy/3"] and "grey" in invalid[0]["error"]
    ok = [r for r in out if not r.get("invalid")]
    assert all(r["success"] for r in ok)
    r = next(r for r in ok if r["task"] == "obstacles/19")
    assert r["category"] == "Collision Avoidance" and r["steps"] == 14 and r["reference_steps"] == 14 and r["reasons"] == []


def test_replay_plan_file(v1_path, tmp_path):
    plans = tmp_path / "plans.jsonl"
    plans.write_text("\n".join(json.dumps(x) for x in [
        {"task": "distance/1", "plan": ["grasp_spoon", "move_to_white_bowl", "scoop", "move_to_blue_bowl", "drop_food", "DONE"], "note": "x"},
        {"task": "general_easy/3", "plan": ["DONE"]},
        {"task": "obstacles/29", "plan": ["empty", "move to green bowl", "pull_bowl_closer", "grasp_spoon", "move_to_gray_bowl", "scoop",
                                          "move_to_green_bowl", "drop_food", "put_spoon_back", "open_dumbwaiter", "move_to_green_bowl",
                                          "put_bowl_into_dumbwaiter", "start_dumbwaiter"]},
        {"task": "nope/1", "plan": ["DONE"]},
    ]) + "\n")
    out = tmp_path / "out" / "r.jsonl"
    assert main(["replay", "--tasks", str(v1_path), "--plans", str(plans), "--json", str(out)]) == 0
    r = rows(out.read_text())
    assert [x["task"] for x in r] == ["distance/1", "general_easy/3", "obstacles/29", "nope/1"]
    assert r[0]["success"] is False and r[0]["steps"] == 6 and r[0]["reference_steps"] == 9
    assert any("too far" in x for x in r[0]["reasons"])
    assert r[1]["invalid"] and r[3]["invalid"]
    assert r[2]["success"] is True and any("DONE" in n for n in r[2]["notes"])


@pytest.mark.parametrize("content, message", [
    ("not json\n", "not a JSON object"),
    ('{"plan": []}\n', '"task"'),
    ('{"task": "a/1", "plan": "grasp_spoon"}\n', "list of skill names"),
    ("", "holds no plans"),
])
def test_unreadable_plan_files_fail_cleanly(tmp_path, capsys, content, message):
    p = tmp_path / "bad.jsonl"
    p.write_text(content)
    assert main(["replay", "--plans", str(p)]) == 2
    assert message in capsys.readouterr().err


def test_unreadable_task_source_fails_cleanly(tmp_path, capsys):
    assert main(["tasks", "list", "--tasks", str(tmp_path / "nothing.yaml")]) == 2
    assert "no such task file" in capsys.readouterr().err


def test_mujoco_world_missing_is_a_clean_error(capsys):
    code = main(["replay", "--sim", "mujoco", "--task", "general_easy/1"])
    err = capsys.readouterr().err
    if code != 0:
        assert code == 2 and "world 'mujoco' is not available" in err
    else:  # the simulation is installed: mujoco is the default world
        assert main(["replay", "--task", "general_easy/1"]) == 0
        assert "in the mujoco world: 1 succeeded" in capsys.readouterr().err


def test_tasks_list_and_show(v1_path, capsys):
    assert main(["tasks", "list", "--tasks", str(v1_path)]) == 0
    out = capsys.readouterr().out
    assert "obstacles/19" in out and "general_easy/3" in out and "INVALID" in out
    assert main(["tasks", "show", "--tasks", str(v1_path), "distance/1", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["oracle_plan"][:2] == ["move_to_white_bowl", "pull_bowl_closer"]
    assert d["goal"]["scoops"][0]["source"] == "white" and d["predicates"]["spoon_on_hand"] is False
    assert main(["tasks", "show", "obstacles/1"]) == 0  # the built-in suite by default


def test_tasks_generate(tmp_path, capsys):
    out = tmp_path / "suite.json"
    assert main(["tasks", "generate", "--seed", "3", "--per-category", "2", "--out", str(out)]) == 0
    assert main(["tasks", "list", "--tasks", str(out), "--json"]) == 0
    listed = rows(capsys.readouterr().out)
    assert len(listed) == 10 and all(not r.get("invalid") for r in listed)
    assert main(["replay", "--tasks", str(out), "--json", "-"]) == 0
    assert all(r["success"] for r in rows(capsys.readouterr().out))


def test_installed_command():
    exe = shutil.which("quarc") or str(__import__("pathlib").Path(sys.executable).with_name("quarc"))
    p = subprocess.run([exe, "planners"], capture_output=True, text=True, timeout=60)
    assert p.returncode == 0 and "oracle" in p.stdout


def test_import_is_cheap():
    code = "import sys, quarc, quarc.tasks, quarc.world.judge; print(sorted(m for m in ('mujoco','numpy','openai','llama_cpp','ray') if m in sys.modules))"
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert p.stdout.strip() == "[]"
