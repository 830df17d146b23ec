"""The evaluation harness: outputs, streaming results, kill-and-resume, workers, Ray."""

import json
import pickle
import os
import random
import signal
import subprocess
import sys
import time

import pytest

from quarc.eval.results import RESULT_KEYS, VOLATILE_KEYS, EpisodeKey, ResultsWriter, read_results
from quarc.eval.runner import EvalConfig, run_eval


def cfg(out, **kw):
    base = dict(tasks="quarc", planners=["oracle", "reference"], sim="symbolic", image_size=None, out=str(out),
                progress=False, cache="off")
    base.update(kw)
    return EvalConfig(**base)


def stable(rows):
    return sorted(({k: v for k, v in r.items() if k not in VOLATILE_KEYS} for r in rows),
                  key=EpisodeKey.of)


def test_outputs_of_a_run(tmp_path):
    summary = run_eval(cfg(tmp_path, limit=2), log=lambda m: None)
    rows = read_results(tmp_path / "results.jsonl")
    assert len(rows) == 2 * 5 * 2
    for r in rows:
        assert set(RESULT_KEYS) <= set(r)
        assert (tmp_path / r["trace"]).is_file()
    conf = json.loads((tmp_path / "config.json").read_text())
    assert conf["config"]["planners"] == ["oracle", "reference"] and "quarc" in conf["versions"]
    assert "git_revision" in conf and conf["episodes"] == 20
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["table"]["oracle"]["Average"] == {"success": 10, "episodes": 10, "rate": 100.0, "errors": 0}
    table = (tmp_path / "table.md").read_text()
    assert "| Collision Avoidance | 100.0 (2/2) | 100.0 (2/2) |" in table
    assert (tmp_path / "success_by_category.png").read_bytes()[:4] == b"\x89PNG"
    assert not (tmp_path / "calls_per_step.png").exists()  # model-free planners: no empty model-calls plot
    assert summary["plots"] == ["success_by_category.png"]
    assert (tmp_path / "report.html").is_file() and summary["report"].endswith("report.html")
    pages = list((tmp_path / "episodes").glob("*.html"))
    assert len(pages) == 20


def test_existing_results_need_resume(tmp_path):
    run_eval(cfg(tmp_path, limit=1, planners=["oracle"]), log=lambda m: None)
    from quarc.errors import QuarcError

    with pytest.raises(QuarcError, match="--resume"):
        run_eval(cfg(tmp_path, limit=1, planners=["oracle"]), log=lambda m: None)
    with pytest.raises(QuarcError, match="other settings"):
        run_eval(cfg(tmp_path, limit=2, planners=["oracle"], resume=True), log=lambda m: None)


def test_torn_last_line_is_repaired_on_resume(tmp_path):
    c = cfg(tmp_path, limit=1, planners=["oracle"])
    run_eval(c, log=lambda m: None)
    path = tmp_path / "results.jsonl"
    full = read_results(path)
    lines = path.read_text().splitlines(keepends=True)
    path.write_text("".join(lines[:2]) + lines[2][: len(lines[2]) // 2])  # a kill in the middle of a write
    assert len(read_results(path)) == 2
    c = c.replace(resume=True)  # the configuration is frozen: workers share it
    run_eval(c, log=lambda m: None)
    again = read_results(path)
    assert stable(again) == stable(full) and len(again) == 5


def _eval_cmd(out, extra=()):
    return [sys.executable, "-m", "quarc", "eval", "--tasks", "quarc", "--planner", "oracle", "--planner", "reference",
            "--sim", "symbolic", "--image-size", "none", "--seeds", "0", "1", "--out", str(out), "--quiet",
            "--cache", "off", *extra]


def test_kill_at_random_moments_then_resume(tmp_path):
    ref_out, out = tmp_path / "whole", tmp_path / "killed"
    subprocess.run(_eval_cmd(ref_out), check=True, capture_output=True, timeout=600)
    reference = read_results(ref_out / "results.jsonl")
    assert len(reference) == 600
    rng = random.Random(1234)
    first = True
    kills = 0
    for _ in range(6):
        p = subprocess.Popen(_eval_cmd(out, () if first else ("--resume",)), stdout=subprocess.DEVNULL,
                             stderr=subprocess.DEVNULL)
        first = False
        time.sleep(rng.uniform(0.8, 3.0))
        if p.poll() is None:
            p.send_signal(signal.SIGKILL)
            kills += 1
        p.wait(timeout=60)
        rows = read_results(out / "results.jsonl")
        ids = [EpisodeKey.of(r) for r in rows]
        assert len(ids) == len(set(ids)), "an episode was recorded twice"
        if len(rows) == 600:
            break
    assert kills >= 1
    subprocess.run(_eval_cmd(out, ("--resume",)), check=True, capture_output=True, timeout=600)
    rows = read_results(out / "results.jsonl")
    assert len(rows) == 600
    assert stable(rows) == stable(reference)
    assert (out / "report.html").is_file()


def test_two_workers_give_the_same_results(tmp_path):
    one = run_eval(cfg(tmp_path / "one", limit=2), log=lambda m: None)
    two = run_eval(cfg(tmp_path / "two", limit=2, workers=2), log=lambda m: None)
    assert one["table"] == two["table"]
    assert stable(read_results(tmp_path / "one" / "results.jsonl")) == stable(read_results(tmp_path / "two" / "results.jsonl"))


def test_selecting_tasks_keeps_nothing_aside_and_the_parents_worker_takes_them_as_given(tmp_path):
    import pickle

    from quarc.eval import selection
    from quarc.eval.selection import select_tasks
    from quarc.eval.worker import Worker

    c = cfg(tmp_path, planners=["reference"], task_ids=["obstacles/2"], paraphrases=2, jitter=2)
    state = {k: v for k, v in vars(selection).items() if not k.startswith("__")}
    _, tasks = select_tasks(c)
    assert {k: v for k, v in vars(selection).items() if not k.startswith("__")} == state  # no cache filled
    variant = next(t for t in tasks if t.id != t.variant_of)
    assert Worker(c, tasks).task(0, variant.id) is variant  # the parent's worker: the selected task itself
    made = pickle.loads(pickle.dumps(Worker(c, tasks))).task(0, variant.id)  # a worker process makes it again
    assert made is not variant and made == variant


def test_ray_backend_on_a_local_instance(tmp_path):
    pytest.importorskip("ray")
    run_eval(cfg(tmp_path / "local", limit=1), log=lambda m: None)
    run_eval(cfg(tmp_path / "ray", limit=1, backend="ray", workers=2), log=lambda m: None)
    assert stable(read_results(tmp_path / "ray" / "results.jsonl")) == stable(read_results(tmp_path / "local" / "results.jsonl"))


def test_progress_lines(capsys):
    from quarc.eval.progress import Progress

    class NotTTY:
        def __init__(self):
            self.text = ""

        def isatty(self):
            return False

        def write(self, s):
            self.text += s

        def flush(self):
            pass

    s = NotTTY()
    p = Progress(total=3, done_rows=[{"success": True, "model_calls": 2, "tokens": 10, "cost_usd": 0.01}], stream=s,
                 log=lambda m: None)
    p.update({"planner": "cot", "task": "a/1", "success": False, "model_calls": 3, "tokens": 5, "cost_usd": 0.02})
    assert "[2/3] 1 left" in s.text and "success 1/2 (50.0%)" in s.text and "calls 5" in s.text
    assert "tokens 15" in s.text and "$0.0300" in s.text and "ETA" in s.text and "FAIL" in s.text


def test_results_writer_appends_whole_lines(tmp_path):
    p = tmp_path / "r.jsonl"
    with ResultsWriter(p) as w:
        for i in range(3):
            w.write(_row(f"general_easy/{i + 1}"))
    assert [r["task"] for r in read_results(p)] == [f"general_easy/{i}" for i in (1, 2, 3)]
    with open(p, "ab") as f:
        f.write(b'{"task": "general_easy/4", "n"')
    assert len(read_results(p, repair=True)) == 3 and p.read_bytes().endswith(b"}\n")
    assert "torn last line" in (tmp_path / "results.corrupt.jsonl").read_text()
    with ResultsWriter(p) as w, pytest.raises(ValueError, match="missing"):
        w.write({"task": "t/1", "n": 1})  # a writer's bug raises; it is never written


def _row(task, **kw):
    r = {"task": task, "category": "Semantic Reasoning", "planner": "oracle", "model": None, "seed": 0,
         "success": True, "reasons": [], "steps": 5, "model_calls": 0, "tokens": 0, "cost_usd": None,
         "wall_s": 0.1, "trace": None}
    r.update(kw)
    return r


class _Broken:
    name = "broken"
    needs_model = False
    uses_image = False
    needs_person = False
    run_settings = ()

    def reset(self, task):
        raise ConnectionError("model server at 127.0.0.1:9 refused the connection")


def test_an_episode_that_cannot_run_is_recorded_and_the_run_goes_on(tmp_path):
    from quarc.planners import registry

    registry.register("broken", _Broken)
    try:
        c = cfg(tmp_path, limit=1, planners=["broken", "oracle"])
        summary = run_eval(c, log=lambda m: None)
        rows = read_results(tmp_path / "results.jsonl")
        broken = [r for r in rows if r["planner"] == "broken"]
        assert len(broken) == 5 and all(not r["success"] and "refused the connection" in r["error"] for r in broken)
        assert summary["table"]["oracle"]["Average"]["success"] == 5
        assert summary["planners"]["broken"]["errors"] == 5
        # a resume keeps them; --retry-errors runs them again (still failing here), once each
        c = c.replace(resume=True, retry_errors=True)
        run_eval(c, log=lambda m: None)
        rows = read_results(tmp_path / "results.jsonl")
        assert len(rows) == 10 and sum(r["planner"] == "broken" for r in rows) == 5
    finally:
        registry.PLANNERS.unregister("broken")


def _eval_args(*argv):
    from quarc.apps.cli import build_parser

    return build_parser().parse_args(["eval", *argv])


def test_backend_options_reach_the_model_and_only_answer_changing_ones_are_identity():
    from quarc.apps.eval_commands import config_from_args
    from quarc.eval.worker import Worker

    args = _eval_args("--model", "served-model", "--base-url", "http://127.0.0.1:9/v1", "--timeout", "3",
                      "--max-retries", "0", "--api-key-env", "MY_LAB_KEY", "--model-option", "vision=false",
                      "--cache", "off")
    c = config_from_args(args)
    assert c.model_options == {"timeout": 3.0, "max_retries": 0, "key_env": "MY_LAB_KEY", "vision": False}
    m = Worker(c).model()
    assert Worker(c).model() is not m and pickle.loads(pickle.dumps(Worker(c))).cfg == c  # each worker makes its own
    info = m.describe() if hasattr(m, "describe") else {}
    assert m.timeout == 3.0 and m.policy.max_retries == 0, info
    slower = config_from_args(_eval_args("--model", "served-model", "--base-url", "http://127.0.0.1:9/v1",
                                         "--timeout", "60", "--model-option", "vision=false", "--cache", "off"))
    assert slower.identity() == c.identity()  # how requests are made is not what the run is
    seeing = config_from_args(_eval_args("--model", "served-model", "--base-url", "http://127.0.0.1:9/v1",
                                         "--cache", "off"))
    assert seeing.identity()["model_options"] == {} != c.identity()["model_options"]


def test_eval_against_a_dead_server_records_failures_and_ends(tmp_path, capsys):
    import socket

    from quarc.apps.cli import main

    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()  # nothing listens there now
    out = tmp_path / "run"
    rc = main(["eval", "--planner", "naive-llm", "--planner", "oracle", "--model", "served-model", "--base-url",
               f"http://127.0.0.1:{port}/v1", "--max-retries", "0", "--timeout", "2", "--cache", "off",
               "--categories", "general_easy", "--limit", "1", "--sim", "symbolic", "--image-size", "none",
               "--out", str(out), "--quiet"])
    assert rc == 1  # an episode ended in an error: the run did not do all it was asked
    rows = {r["planner"]: r for r in read_results(out / "results.jsonl")}
    assert rows["oracle"]["success"] and not rows["naive-llm"]["success"]
    assert "127.0.0.1" in rows["naive-llm"]["error"] or "connect" in rows["naive-llm"]["error"].lower()
    assert rows["naive-llm"]["model"] == "served-model" and rows["naive-llm"]["error_kind"] == "unavailable"
    assert rows["oracle"]["model"] is None  # a model-free planner
    captured = capsys.readouterr()
    assert "| Semantic Reasoning | 0/0 (1 error) | 100.0 (1/1) |" in captured.out
    assert "ended in errors" in captured.err
    conf = json.loads((out / "config.json").read_text())["config"]
    assert conf["model_options"]["max_retries"] == 0


def test_a_worker_gives_its_embedded_model_a_share_of_the_cpus(monkeypatch):
    import os

    from quarc.eval.worker import share_cpus
    from quarc.models.local import THREADS_ENV, cpu_count

    cpus = len(os.sched_getaffinity(0))
    monkeypatch.delenv(THREADS_ENV, raising=False)
    share_cpus(2)
    assert cpu_count() == max(1, cpus // 2)
    monkeypatch.delenv(THREADS_ENV, raising=False)
    share_cpus(4 * cpus)
    assert cpu_count() == 1
    monkeypatch.setenv(THREADS_ENV, "3")  # the user's choice stands
    share_cpus(2)
    assert cpu_count() == 3


def test_observations_default_to_the_papers_1920x1080():
    from quarc.apps.cli import build_parser
    from quarc.apps.eval_commands import config_from_args

    p = build_parser()
    assert config_from_args(p.parse_args(["eval"])).image_size == (1920, 1080) == EvalConfig().image_size
    assert p.parse_args(["bench", "loop"]).image_size == (1920, 1080)
    assert p.parse_args(["eval", "--image-size", "960x540"]).image_size == (960, 540)
    assert p.parse_args(["eval", "--image-size", "none"]).image_size is None
