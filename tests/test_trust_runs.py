"""Run folders as a matrix: each kind of corruption or interruption of a finished run, and what
``report`` and ``--resume`` make of it. The score is always the run's, or a clear refusal; no
valid row is ever rerun, dropped or counted twice; what is set aside is kept with its line."""

from __future__ import annotations

import json
import shutil
import signal
import subprocess
import sys
import time

import pytest

from quarc.apps.cli import main
from quarc.eval.results import EpisodeKey, read_results

ARGS = ["eval", "--tasks", "quarc", "--planner", "oracle", "--planner", "reference", "--sim", "symbolic",
        "--image-size", "none", "--limit", "1", "--cache", "off", "--quiet"]


def _cli(argv, capsys):
    try:
        rc = main(argv)
    except SystemExit as e:
        rc = e.code
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    out = tmp_path_factory.mktemp("runs") / "whole"
    assert main([*ARGS, "--out", str(out)]) == 0
    return out


def _table(out_text: str) -> str:
    return "\n".join(x for x in out_text.splitlines() if x.startswith("|"))


def _lines(path):
    return path.read_bytes().split(b"\n")[:-1]


_NO_NEWLINE = b"<no newline>"


def _write(path, lines):
    text = b"".join(x + b"\n" for x in lines)
    path.write_bytes(text.replace(_NO_NEWLINE + b"\n", b""))


def _row(line: bytes) -> dict:
    return json.loads(line)


# (name, how the results file is changed, the line numbers reported, the episodes rerun by --resume)
def _garbage_middle(lines):
    return lines[:4] + [b"this is not json"] + lines[4:], [5], 0


def _torn_tail(lines):  # a kill in the middle of a write: the last line has no newline
    return lines[:-1] + [lines[-1][: len(lines[-1]) // 2] + _NO_NEWLINE], [10], 1


def _duplicate(lines):
    return lines[:3] + [lines[2]] + lines[3:], [4], 0


def _conflicting_duplicate(lines):
    r = _row(lines[2])
    r["success"] = not r["success"]
    if not r["success"]:
        r["reasons"] = ["edited"]
    return lines + [json.dumps(r).encode()], [11], 0


def _wrong_type(lines):
    r = _row(lines[6])
    r["success"] = "yes"
    return lines[:6] + [json.dumps(r).encode()] + lines[7:], [7], 1


def _nan(lines):
    return lines[:1] + [lines[1].replace(b'"wall_s": ', b'"wall_s": NaN, "x": ')] + lines[2:], [2], 1


def _binary(lines):
    return lines[:8] + [b"\xff\xfe\x00garbage"] + lines[8:], [9], 0


def _other_shape(lines):
    return lines + [json.dumps({"task": "general_easy/1", "invalid": True, "error": "x"}).encode()], [11], 0


def _deleted_rows(lines):
    return lines[:3] + lines[6:], [], 3


def _edited(line: bytes, **change) -> bytes:
    return json.dumps({**_row(line), **change}).encode()


def _row_of_another_run(lines):  # valid rows, but of episodes this run does not hold: no score of it
    return lines + [_edited(lines[0], task="general_easy/2"), _edited(lines[1], seed=7),
                    _edited(lines[2], planner="cot", model="local")], [11, 12, 13], 0


def _row_of_another_model(lines):
    return lines[:4] + [_edited(lines[4], model="gpt-4o")] + lines[5:], [5], 1


CORRUPTIONS = [_garbage_middle, _torn_tail, _duplicate, _conflicting_duplicate, _wrong_type, _nan, _binary,
               _other_shape, _deleted_rows, _row_of_another_run, _row_of_another_model]


@pytest.mark.parametrize("corrupt", CORRUPTIONS, ids=[c.__name__.strip("_") for c in CORRUPTIONS])
def test_report_and_resume_after_corruption(finished, tmp_path, capsys, corrupt):
    rc, out, _ = _cli(["report", str(finished)], capsys)
    assert rc == 0
    truth = _table(out)
    run = tmp_path / "run"
    shutil.copytree(finished, run)
    marked = []  # every valid row gets a wall time no rerun can have, to tell kept rows from reruns
    for i, line in enumerate(_lines(run / "results.jsonl")):
        r = _row(line)
        r["wall_s"] = 1000.0 + i
        marked.append(json.dumps(r).encode())
    original = {EpisodeKey.of(r): r for r in map(_row, marked)}
    lines, reported, rerun = corrupt(marked)
    _write(run / "results.jsonl", lines)

    # report: the same warnings with line numbers, the score of the valid rows, a non-zero exit
    rc, out, err = _cli(["report", str(run)], capsys)
    assert rc == 1
    for n in reported:
        assert f"results.jsonl:{n}: " in err
    if not rerun:
        assert _table(out) == truth  # nothing valid was lost: the score is the run's
    else:
        assert f"{rerun} episode(s) not run; --resume continues" in err

    # --resume: sets the lines aside (kept), reruns only what is missing, ends with the run's score
    rc, out, err = _cli([*ARGS, "--out", str(run), "--resume"], capsys)
    assert rc == 0, err
    assert _table(out) == truth
    for n in reported:
        assert f"results.jsonl:{n}: " in err
    rows = read_results(run / "results.jsonl")
    assert not rows.aside and len(rows) == len(original)
    kept = sum(1 for r in rows if r == original[EpisodeKey.of(r)])
    assert kept == len(original) - rerun  # a rerun would differ in wall_s: valid rows were not rerun
    if reported:
        aside = [json.loads(x) for x in (run / "results.corrupt.jsonl").read_text().splitlines()]
        assert [a["line"] for a in aside] == reported
    rc, out, err = _cli(["report", str(run)], capsys)
    assert rc == 0 and _table(out) == truth and "warning" not in err


def test_folders_that_hold_no_run_are_refused(finished, tmp_path, capsys):
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "results.jsonl").write_text("my own notes\n")
    (mine / "notes.txt").write_text("keep me")
    for extra, fragment in ((["--resume"], "holds no quarc run"), ([], "already holds a run")):
        rc, _, err = _cli([*ARGS, "--out", str(mine), *extra], capsys)
        assert rc == 2 and fragment in err, err
    other = tmp_path / "other"
    other.mkdir()
    (other / "notes.txt").write_text("keep me")
    rc, _, err = _cli([*ARGS, "--out", str(other)], capsys)
    assert rc == 2 and "is not empty" in err
    rc, _, err = _cli(["report", str(other)], capsys)
    assert rc == 2 and "holds no quarc run" in err
    assert (mine / "results.jsonl").read_text() == "my own notes\n" and (other / "notes.txt").read_text() == "keep me"
    assert sorted(p.name for p in mine.iterdir()) == ["notes.txt", "results.jsonl"]

    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "config.json").write_text(json.dumps({"name": "another tool"}))
    for argv in ([*ARGS, "--out", str(foreign), "--resume"], ["report", str(foreign)]):
        rc, _, err = _cli(argv, capsys)
        assert rc == 2 and "not the configuration of a quarc run" in err
    rc, _, err = _cli([*ARGS, "--out", str(finished)], capsys)
    assert rc == 2 and "already holds a run" in err and "--resume" in err
    other_limit = [a if a != "1" else "2" for a in ARGS]
    rc, _, err = _cli([*other_limit, "--out", str(finished), "--resume"], capsys)
    assert rc == 2 and "other settings (limit)" in err


def test_resume_of_an_empty_or_missing_folder_starts_the_run(tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    for name in ("empty", "missing"):
        rc, _, err = _cli([*ARGS, "--out", str(tmp_path / name), "--resume"], capsys)
        assert rc == 0 and "nothing to resume" in err and len(read_results(tmp_path / name / "results.jsonl")) == 10


def test_config_json_names_the_suite_version(finished):
    rec = json.loads((finished / "config.json").read_text())
    assert rec["format"] == "quarc-run/1"
    digest = rec["suite"].pop("digest")
    assert rec["suite"] == {"source": "suite:quarc", "version": 3, "tasks": 150, "invalid": 0}
    assert len(digest) == 16 and int(digest, 16) >= 0


def test_resume_refuses_tasks_that_changed_since_the_run_started(tmp_path, capsys):
    import yaml

    from test_trust_tasks import V1_TASK

    src = tmp_path / "tasks"
    src.mkdir()
    other = dict(V1_TASK, instruction="Put one scoop of bubble into the grey bowl.")
    (src / "t.yaml").write_text(yaml.safe_dump({"general_easy": {1: V1_TASK}, "distance": {1: other}}))
    argv = ["eval", "--tasks", str(src), "--planner", "reference", "--sim", "symbolic", "--image-size", "none",
            "--quiet", "--out", str(tmp_path / "run")]
    assert _cli(argv, capsys)[0] == 0
    kept = (src / "t.yaml").read_text()
    (src / "t.yaml").write_text(kept.replace("Put one scoop", "Put two scoops"))
    rc, _, err = _cli([*argv, "--resume"], capsys)
    assert rc == 2 and "changed since the run" in err
    (src / "t.yaml").write_text(kept)
    assert _cli([*argv, "--resume"], capsys)[0] == 0


def _children(pid: int) -> list[int]:
    r = subprocess.run(["pgrep", "-P", str(pid)], capture_output=True, text=True)
    return [int(x) for x in r.stdout.split()]


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split(") ")[-1][0] != "Z"  # a zombie is dead, only not reaped yet
    except OSError:
        return False


# Ctrl-C (SIGINT) and a kill (SIGTERM: `kill`, a job scheduler) end a run alike: the finished
# episodes kept, the workers stopped, one line, --resume completes the run
@pytest.mark.parametrize("sig, workers, word, code", [(signal.SIGINT, 1, "interrupted", 130),
                                                      (signal.SIGTERM, 2, "terminated", 143)],
                         ids=["ctrl-c", "sigterm with workers"])
def test_an_interrupt_keeps_every_finished_episode_and_resume_completes(tmp_path, sig, workers, word, code):
    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "quarc", *[a for a in ARGS if a not in ("--limit", "1")], "--out", str(out),
           "--workers", str(workers)]
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 300
    while time.time() < deadline and p.poll() is None:
        f = out / "results.jsonl"
        if f.exists() and f.read_bytes().count(b"\n") >= 3:
            break
        time.sleep(0.02)
    children = _children(p.pid)
    p.send_signal(sig)
    _, err = p.communicate(timeout=120)
    if p.returncode == 0:
        pytest.skip("the run finished before the signal reached it")
    kept = len(read_results(out / "results.jsonl"))
    assert p.returncode == code and "Traceback" not in err, err
    assert err.strip().splitlines()[-1] == (f"quarc: {word}; {kept} episode(s) kept in {out / 'results.jsonl'}; "
                                            "--resume continues")
    deadline = time.time() + 10
    while any(_alive(c) for c in children) and time.time() < deadline:
        time.sleep(0.1)
    assert not [c for c in children if _alive(c)], "workers outlived the run"
    r = subprocess.run([*cmd, "--resume"], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    rows = read_results(out / "results.jsonl")
    assert len(rows) == 300 and not rows.aside and all(x["success"] for x in rows)
    assert "| Average | 100.0 (150/150) | 100.0 (150/150) |" in r.stdout


def _free_port() -> int:
    """A loopback port nothing listens on (a dead model server)."""
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_a_dead_backend_trips_the_breaker(tmp_path, capsys):
    port = _free_port()
    out = tmp_path / "run"
    argv = ["eval", "--planner", "naive-llm", "--model", "served-model", "--base-url", f"http://127.0.0.1:{port}/v1",
            "--max-retries", "0", "--timeout", "2", "--cache", "off", "--categories", "distance", "--limit", "5",
            "--sim", "symbolic", "--image-size", "none", "--quiet", "--stop-after-unreachable", "2", "--out", str(out),
            "--concurrency", "1"]
    rc, stdout, err = _cli(argv, capsys)
    assert rc == 1
    rows = read_results(out / "results.jsonl")
    assert len(rows) == 2 and all(r["error_kind"] == "unavailable" and r["model"] == "served-model" for r in rows)
    assert "stopped after 2 episodes in a row could not reach the model" in err and "3 episode(s) not run" in err
    assert "| Reachability Analysis | 0/0 (2 errors) |" in stdout
    # the server is still dead: --resume --retry-errors tries again and stops again, nothing counted twice
    rc, stdout, err = _cli([*argv, "--resume", "--retry-errors"], capsys)
    assert rc == 1 and len(read_results(out / "results.jsonl")) == 2


def test_a_dead_backend_with_episodes_in_flight(tmp_path, capsys):
    """By default a model behind a server has several episodes in flight: those already started
    end as errors once the breaker trips, each recorded once, and no new one starts."""
    port = _free_port()
    out = tmp_path / "run"
    argv = ["eval", "--planner", "naive-llm", "--model", "served-model", "--base-url", f"http://127.0.0.1:{port}/v1",
            "--max-retries", "0", "--timeout", "2", "--cache", "off", "--limit", "4",
            "--sim", "symbolic", "--image-size", "none", "--quiet", "--stop-after-unreachable", "2", "--out", str(out)]
    rc, stdout, err = _cli(argv, capsys)
    assert rc == 1
    rows = read_results(out / "results.jsonl")
    ids = [r["task"] for r in rows]
    assert 2 <= len(rows) < 20 and len(set(ids)) == len(ids)
    assert all(r["error_kind"] == "unavailable" for r in rows)
    assert f"{20 - len(rows)} episode(s) not run" in err


@pytest.mark.parametrize("size", [[], ["--image-size", "320x180"]], ids=["default image size", "320x180"])
def test_a_run_with_images_is_reported_and_resumed(tmp_path, capsys, size):
    # config.json holds the image size as a JSON list: it reads back as the same run's
    argv = [a for a in ARGS if a not in ("--image-size", "none")] + size
    argv = [*argv[:argv.index("--limit")], "--task", "distance/1", "--task", "obstacles/2", *argv[argv.index("--limit"):]]
    out = tmp_path / "run"
    rc, first, err = _cli([*argv, "--out", str(out)], capsys)
    assert rc == 0, err
    rc, again, err = _cli(["report", str(out)], capsys)
    assert rc == 0 and _table(again) == _table(first), err
    rc, resumed, err = _cli([*argv, "--out", str(out), "--resume"], capsys)
    assert rc == 0 and _table(resumed) == _table(first), err
    assert len(read_results(out / "results.jsonl")) == 4


def test_invalid_tasks_of_the_source_are_reported_not_dropped_silently(tmp_path, capsys):
    import yaml

    from test_trust_tasks import V1_TASK

    src = tmp_path / "tasks"
    src.mkdir()
    (src / "good.yaml").write_text(yaml.safe_dump({"general_easy": {1: V1_TASK}}))
    bad = json.loads(json.dumps(V1_TASK))
    bad["containers"][0]["x"] = 3.54  # a digit typo: the bowl is off the table
    (src / "bad.yaml").write_text(yaml.safe_dump({"distance": {1: bad}}))
    argv = ["eval", "--tasks", str(src), "--planner", "reference", "--sim", "symbolic", "--image-size", "none",
            "--quiet", "--out", str(tmp_path / "run")]
    for cmd in (argv, ["report", str(tmp_path / "run")]):
        rc, out, err = _cli(cmd, capsys)
        assert rc == 0 and "| Average | 100.0 (1/1) |" in out
        assert "warning: 1 task(s) of" in err and "(distance/1)" in err and "invalid_tasks.json" in err
    assert json.loads((tmp_path / "run" / "summary.json").read_text())["invalid_tasks"] == 1
    assert "does not put the bowl on the table" in (tmp_path / "run" / "report.html").read_text()
    (src / "good.yaml").unlink()  # nothing usable is left: refused with the first reason
    rc, _, err = _cli([*argv[:-1], str(tmp_path / "run2")], capsys)
    assert rc == 2 and "holds no usable task: 1 invalid" in err and "does not put the bowl on the table" in err


def test_models_try_on_a_dead_backend_is_an_error_not_a_failure(tmp_path, capsys):
    port = _free_port()
    out = tmp_path / "try.jsonl"
    rc, stdout, err = _cli(["models", "try", "--model", "served-model", "--base-url", f"http://127.0.0.1:{port}/v1",
                            "--max-retries", "0", "--planner", "naive-llm", "--task", "distance/1", "--json", str(out)],
                           capsys)
    assert rc == 1 and "distance/1: error (no score)" in stdout
    assert "1 of 1 episode(s) ended in errors" in err
    (row,) = [json.loads(x) for x in out.read_text().splitlines()]
    assert row["error_kind"] == "unavailable" and row["model"] == "served-model" and not row["success"]
