"""The suites layer against the layers beside it: reading a task file needs no world, loading
checks every task with the judge, and the suites' own verdict on a plan is the one `quarc replay`
gives in the symbolic world.
"""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
from wrong_plans import MUTATIONS, mutate

from quarc.eval.replay import replay
from quarc.suites import load_tasks
from quarc.suites.verify import judged
from quarc.tasks import read_tasks

FILE = (
    "obstacles:\n"
    "  1: {instruction: hi, answer: [grasp_spoon, move_to_blue_bowl, scoop, move_to_red_bowl, drop_food,"
    " put_spoon_back, DONE], containers: [{x: 0.45, y: 0.0, color: red, food: {type: None}},"
    " {x: 0.45, y: 0.2, color: blue, food: {type: ball, foodname: [bubble], amount: 1600}}]}\n"
    "  2: {instruction: hi, answer: [DONE], containers: [{x: 0.4, y: 0.0, color: red, food: {type: None}}]}\n"
)


def test_reading_a_task_file_imports_no_world(tmp_path):
    p = tmp_path / "t.yaml"
    p.write_text(FILE)
    probe = (f"from quarc.tasks import read_tasks\nts = read_tasks({str(p)!r})\nimport sys\n"
             "print([len(ts.tasks), sorted({m.split('.')[1] for m in sys.modules if m.startswith('quarc.')})])")
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    n, parts = json.loads(out.stdout.strip().splitlines()[-1].replace("'", '"'))
    assert n == 2 and set(parts) <= {"tasks", "registry", "errors", "strict"}, parts


def test_loading_checks_every_task_with_the_judge_reading_does_not(tmp_path):
    p = tmp_path / "t.yaml"
    p.write_text(FILE)
    assert [t.id for t in read_tasks(p).tasks] == ["obstacles/1", "obstacles/2"] and not read_tasks(p).invalid
    ts = load_tasks(p)
    assert [t.id for t in ts.tasks] == ["obstacles/1"]
    assert [i.id for i in ts.invalid] == ["obstacles/2"] and "achieves nothing the judge checks" in ts.invalid[0].error


def _agree(tasks) -> int:
    n = 0
    for t in tasks:
        plans = [list(t.answer)] + [p for k in MUTATIONS if (p := mutate(t, k)) is not None]
        for plan in plans:
            want = replay(t, plan, sim="symbolic", no_return=False)[0].verdict
            assert judged(t, plan) == want, (t.id, plan)
            n += 1
    return n


@pytest.mark.parametrize("suite", ["quarc", "quarc-plus"])
def test_the_suites_verdict_is_quarc_replays_on_every_reference_and_wrong_plan(suite):
    """The generators and the variant checks judge with :func:`judged` (the suites may not import
    the evaluation): it must give the very verdict of ``quarc replay --sim symbolic``."""
    assert _agree(load_tasks(suite).tasks) > 1000


def test_the_suites_verdict_is_quarc_replays_on_v1(v1):
    assert _agree(v1.tasks) > 900
