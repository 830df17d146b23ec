"""Many episodes in flight (``quarc eval --concurrency K``) and the shared rate limiter.

Real sockets on 127.0.0.1: the package's reference server (:mod:`quarc.apps.reference_server`)
for whole runs, the misbehaving fake server for 429s. Symbolic world (cheap); the MuJoCo check of
the same is slow.
"""

import asyncio
import json
import os
import threading
import time

import pytest

from fake_openai import FakeOpenAI
from row_helpers import untimed
from quarc.apps.reference_server import MODEL_NAME, ReferenceServer
from quarc.errors import QuarcError
from quarc.eval.results import EpisodeKey, read_results
from quarc.eval.runconfig import DEFAULT_SERVER_CONCURRENCY, check_config, concurrency
from quarc.eval.runner import EvalConfig, run_eval
from quarc.models import create
from quarc.models.base import GenerationParams, Message
from quarc.models.ratelimit import RateLimiter

#: Fields that say how long something took, not what happened.


def _cfg(url, out, **kw) -> EvalConfig:
    base = dict(tasks="quarc", planners=["cot-sc-sa"], model=MODEL_NAME, base_url=url, limit=1, sim="symbolic",
                image_size=None, cache="off", out=str(out), progress=False, model_options={"max_retries": 0})
    base.update(kw)
    return EvalConfig(**base)


def _rows(out) -> list[dict]:
    return list(read_results(out / "results.jsonl"))



def _by_episode(out) -> dict:
    rows = _rows(out)
    keys = [EpisodeKey.of(r) for r in rows]
    assert len(keys) == len(set(keys)), "an episode was counted twice"
    return {k: untimed(r) for k, r in zip(keys, rows)}


def _traces(out) -> dict:
    return {p.name: untimed(json.loads(p.read_text())) for p in sorted((out / "traces").glob("*.json"))}


def test_episodes_in_flight_give_the_rows_and_traces_of_a_sequential_run(reference_server, tmp_path):
    a, b = tmp_path / "seq", tmp_path / "par"
    run_eval(_cfg(reference_server.url, a, concurrency=1), log=lambda m: None)
    t0 = time.perf_counter()
    run_eval(_cfg(reference_server.url, b, concurrency=5), log=lambda m: None)
    assert time.perf_counter() - t0 < 30
    seq, par = _by_episode(a), _by_episode(b)
    assert len(seq) == 5 and seq == par
    assert all(r["success"] and r["model_calls"] > 0 for r in seq.values())
    assert _traces(a) == _traces(b)
    rec = json.loads((b / "config.json").read_text())
    assert rec["config"]["concurrency"] == 5


@pytest.mark.slow  # spawns two worker processes
def test_workers_times_concurrency_in_flight_give_the_same_rows(reference_server, tmp_path):
    a, b = tmp_path / "seq", tmp_path / "par"
    run_eval(_cfg(reference_server.url, a, concurrency=1, categories=["general_easy", "distance"], limit=2),
             log=lambda m: None)
    run_eval(_cfg(reference_server.url, b, concurrency=2, workers=2, categories=["general_easy", "distance"],
                  limit=2), log=lambda m: None)
    seq = _by_episode(a)
    assert len(seq) == 4 and seq == _by_episode(b)


def test_a_killed_run_resumes_with_every_episode_once(reference_server, tmp_path):
    out = tmp_path / "run"
    run_eval(_cfg(reference_server.url, out, concurrency=4), log=lambda m: None)
    full = _by_episode(out)
    lines = (out / "results.jsonl").read_text().splitlines(keepends=True)
    (out / "results.jsonl").write_text("".join(lines[:2]) + lines[2][:40])  # killed while writing the third row
    run_eval(_cfg(reference_server.url, out, concurrency=4, resume=True), log=lambda m: None)
    assert _by_episode(out) == full


@pytest.mark.slow  # two quarc processes: ~13 s on the loaded machine
def test_a_run_killed_with_episodes_in_flight_loses_nothing_written(builtin, tmp_path):
    import os  # only here: the kill
    import signal
    import subprocess
    import sys
    from pathlib import Path

    srv = ReferenceServer("127.0.0.1", 0, builtin.tasks, latency_s=0.15)
    t = threading.Thread(target=srv.serve_forever, kwargs={"poll_interval": 0.05}, daemon=True)
    t.start()
    out = tmp_path / "run"
    try:
        argv = [str(Path(sys.executable).with_name("quarc")), "eval", "--model", MODEL_NAME, "--base-url", srv.url,
                "--limit", "2", "--sim", "symbolic", "--image-size", "none", "--cache", "off", "--quiet",
                "--concurrency", "4", "--out", str(out)]
        p = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        end = time.monotonic() + 120
        while p.poll() is None and time.monotonic() < end and (
                not (out / "results.jsonl").exists() or len((out / "results.jsonl").read_text().splitlines()) < 3):
            time.sleep(0.05)
        assert p.poll() is None, "the run ended before it could be killed"
        os.kill(p.pid, signal.SIGKILL)  # no handler runs: whatever is on disk is what a crash leaves
        p.wait()
        kept = _by_episode(out)
        assert 3 <= len(kept) < 10
        r = subprocess.run(argv + ["--resume"], capture_output=True, text=True, timeout=300)
        assert r.returncode == 0, r.stderr[-1500:]
    finally:
        srv.shutdown()
        srv.server_close()
    final = _by_episode(out)  # asserts every episode once
    assert len(final) == 10 and all(final[k] == v for k, v in kept.items())


def test_errored_episodes_rerun_once_with_retry_errors(builtin, tmp_path):
    from fake_openai import reference_answerer  # the fake server answers one task's reference

    task = builtin.get("general_easy/1")
    out = tmp_path / "run"
    with FakeOpenAI(reference_answerer(task)) as srv:
        srv.push("500", "500")  # two episodes fail at their first call (no retries)
        cfg = _cfg(srv.url, out, task_ids=["general_easy/1"], seeds=[0, 1, 2, 3], limit=None, concurrency=4,
                   model="fake-model")
        run_eval(cfg, log=lambda m: None)
        rows = _rows(out)
        assert len(rows) == 4 and sum(1 for r in rows if r.get("error")) == 2
        run_eval(_cfg(srv.url, out, task_ids=["general_easy/1"], seeds=[0, 1, 2, 3], limit=None, concurrency=4,
                      model="fake-model", resume=True, retry_errors=True), log=lambda m: None)
    rows = _rows(out)
    assert sorted(r["seed"] for r in rows) == [0, 1, 2, 3]
    assert all(r["success"] and not r.get("error") for r in rows)


def test_one_429_pauses_every_request_for_the_servers_delay(builtin):
    with FakeOpenAI(lambda body: "Output: A") as srv:
        m = create("fake-model", base_url=srv.url, max_retries=2, timeout=5)
        msg = [Message("user", "Iteration 1:")]
        m.complete(msg, GenerationParams(max_tokens=8))  # the client is up: its start is not the pause
        srv.push("429:1.5")
        out: list = []
        first = threading.Thread(target=lambda: out.append(m.complete(msg, GenerationParams(max_tokens=8))))
        first.start()
        while len(srv.chat_requests) < 2:
            time.sleep(0.01)
        t429 = srv.chat_requests[1]["t"]
        time.sleep(0.2)  # the 429 has been answered; three more episodes ask now
        others = [threading.Thread(target=lambda: out.append(m.complete(msg, GenerationParams(max_tokens=8))))
                  for _ in range(3)]
        for t in others:
            t.start()
        for t in [first, *others]:
            t.join(timeout=20)
        later = srv.chat_requests[2:]
        assert len(later) == 4 and len(out) == 4  # the retry and the three others
        assert min(r["t"] for r in later) >= t429 + 1.4, [round(r["t"] - t429, 2) for r in later]
        assert out[0].retries == 1 or any(c.retries == 1 for c in out)


class _Clock:
    def __init__(self):
        self.t = 0.0
        self.slept: list[float] = []

    def __call__(self):
        return self.t

    def sleep(self, d):
        self.slept.append(d)
        self.t += d


def _acquire(lim, tokens=0):
    return asyncio.run(lim.acquire(tokens))


def test_rpm_admits_that_many_requests_a_minute():
    c = _Clock()
    lim = RateLimiter(rpm=3, clock=c, sleep=c.sleep)
    for _ in range(3):
        _acquire(lim)
    assert c.slept == []
    c.t = 10.0
    _acquire(lim)  # the fourth waits for the first to leave the window
    assert c.slept == [50.0] and c.t == 60.0


def test_tpm_counts_the_tokens_the_server_reported():
    c = _Clock()
    lim = RateLimiter(tpm=1000, clock=c, sleep=c.sleep)
    e = _acquire(lim, 900)
    RateLimiter.settle(e, 300)  # the server said the request took 300
    _acquire(lim, 600)
    assert c.slept == []
    _acquire(lim, 200)  # 300 + 600 + 200 > 1000: waits for the first to leave the window
    assert c.slept == [60.0]
    big = RateLimiter(tpm=100, clock=c, sleep=c.sleep)
    _acquire(big, 500)  # larger than the budget: goes alone in an empty window
    _acquire(big, 1)
    assert c.slept[-1] == 60.0


def test_a_pause_holds_everybody():
    c = _Clock()
    lim = RateLimiter(clock=c, sleep=c.sleep)
    lim.pause(7.0)
    _acquire(lim)
    _acquire(lim)
    assert c.slept == [7.0] and c.t == 7.0


@pytest.mark.parametrize("kw, needle", [
    (dict(model="local", base_url=None), "only acts on a model behind a server"),
    (dict(model="scripted:a", base_url=None), "only acts on a model behind a server"),
    (dict(planners=["oracle"], base_url=None, model_options={}), "only acts on a model behind a server"),
])
def test_concurrency_that_would_do_nothing_is_refused(tmp_path, kw, needle):
    cfg = _cfg("http://127.0.0.1:9/v1", tmp_path / "x", concurrency=4, **kw)
    with pytest.raises(QuarcError) as e:
        check_config(cfg)
    assert needle in str(e.value) and "\n" not in str(e.value)


def test_rate_limits_of_a_model_in_the_process_are_refused(tmp_path):
    cfg = _cfg(None, tmp_path / "x", model="local", base_url=None, model_options={"rpm": 60})
    with pytest.raises(QuarcError, match="--rpm limits the requests to a model server"):
        check_config(cfg)


def test_concurrency_defaults_to_several_only_for_a_model_behind_a_server(tmp_path):
    assert concurrency(_cfg("http://127.0.0.1:9/v1", tmp_path)) == DEFAULT_SERVER_CONCURRENCY > 1
    assert concurrency(_cfg("http://127.0.0.1:9/v1", tmp_path, backend="ray")) == DEFAULT_SERVER_CONCURRENCY
    check_config(_cfg("http://127.0.0.1:9/v1", tmp_path / "r", backend="ray", concurrency=4))  # per Ray worker
    assert concurrency(_cfg("http://127.0.0.1:9/v1", tmp_path, planners=["oracle"])) == 1
    assert concurrency(_cfg("http://127.0.0.1:9/v1", tmp_path, concurrency=16)) == 16
    assert concurrency(_cfg(None, tmp_path, model="local", base_url=None)) == 1


def test_the_cli_takes_concurrency_rpm_and_tpm():
    from quarc.apps.cli import build_parser  # the command line, as a user types it
    from quarc.apps.eval_commands import config_from_args

    args = build_parser().parse_args(["eval", "--model", "m", "--base-url", "http://127.0.0.1:9/v1", "--concurrency",
                                      "16", "--rpm", "500", "--tpm", "90000", "--sim", "symbolic"])
    cfg = config_from_args(args)
    assert cfg.concurrency == 16 and cfg.model_options["rpm"] == 500 and cfg.model_options["tpm"] == 90000
    assert "rpm" not in cfg.identity()["model_options"]  # a resumed run may change its pace
    check_config(cfg)


@pytest.mark.slow
def test_in_mujoco_episodes_in_threads_give_the_rows_of_a_sequential_run(reference_server, tmp_path):
    """Threads share the process's MuJoCo: the reach engines are per thread, compiling and GL are
    serialised; the rows, traces and images' paths are those of a sequential run."""
    a, b = tmp_path / "seq", tmp_path / "par"
    kw = dict(sim="mujoco", physics="fast", image_size=(480, 270), model_options={"max_retries": 0, "vision": True})
    run_eval(_cfg(reference_server.url, a, concurrency=1, **kw), log=lambda m: None)
    run_eval(_cfg(reference_server.url, b, concurrency=5, **kw), log=lambda m: None)
    seq, par = _by_episode(a), _by_episode(b)
    assert len(seq) == 5 and seq == par
    assert _traces(a) == _traces(b)
    imgs = sorted(p.relative_to(a) for p in (a / "images").rglob("*.png"))
    assert imgs and imgs == sorted(p.relative_to(b) for p in (b / "images").rglob("*.png"))
    assert all((a / p).read_bytes() == (b / p).read_bytes() for p in imgs)  # the same pixels


def test_bench_sweep_against_the_loopback_server(tmp_path):
    from quarc.apps.bench_sweep import bench_sweep, model_bound_makespan  # starts the server process

    assert model_bound_makespan([2, 2, 1], 1.0, 2) == 3.0  # two slots: 2 | 2, then 1 after the first
    assert model_bound_makespan([3, 1, 1, 1], 1.0, 2) == 3.0
    r = bench_sweep(latency_s=0.02, concurrency=5, sim="symbolic", image_size=None, limit=1, out=str(tmp_path / "run"))
    for k in ("episodes_per_minute", "model_bound_episodes_per_minute", "ratio", "in_flight", "latency_s", "episodes",
              "mb_per_episode"):
        assert k in r
    assert r["episodes"] == 5 and r["successes"] == 5 and r["in_flight"] == 5 and r["latency_s"] == 0.02
    assert r["model_calls"] == sum(x["model_calls"] for x in read_results(tmp_path / "run" / "results.jsonl"))
    assert 0 < r["episodes_per_minute"] and 0 < r["ratio"] <= 1.1


def test_bench_sweep_with_seeds_and_a_pool_of_worlds(tmp_path, monkeypatch):
    """--seeds N runs every task N times; --worlds sets the run's pool, and the environment is
    given back after."""
    from quarc.apps.bench_sweep import bench_sweep  # starts the server process

    monkeypatch.delenv("QUARC_WORLDS", raising=False)
    monkeypatch.delenv("QUARC_SLOTS", raising=False)
    r = bench_sweep(latency_s=0.02, concurrency=4, sim="symbolic", image_size=None, limit=1, seeds=2, worlds="1",
                    slots="1", out=str(tmp_path / "run"))
    rows = list(read_results(tmp_path / "run" / "results.jsonl"))
    assert r["episodes"] == 10 and sorted({x["seed"] for x in rows}) == [0, 1] and r["successes"] == 10
    assert r["seeds"] == 2 and r["worlds"] == "1" and "QUARC_WORLDS" not in os.environ
    assert r["slots"] == "1" and "QUARC_SLOTS" not in os.environ
    monkeypatch.setenv("QUARC_WORLDS", "lots")
    with pytest.raises(QuarcError, match="QUARC_WORLDS"):
        bench_sweep(latency_s=0.02, concurrency=2, sim="symbolic", image_size=None, limit=1, out=str(tmp_path / "r2"))
    monkeypatch.delenv("QUARC_WORLDS")
    with pytest.raises(QuarcError, match="QUARC_SLOTS"):  # refused before the server starts
        bench_sweep(latency_s=0.02, concurrency=2, sim="symbolic", image_size=None, limit=1, slots="-3",
                    out=str(tmp_path / "r3"))
    assert not (tmp_path / "r3").exists()


def test_bench_sweep_runs_each_level_and_stops_one_over_the_memory_limit(tmp_path):
    from quarc.apps.bench_sweep import bench_sweep_levels  # starts a process per level

    kw = dict(latency_s=0.02, sim="symbolic", image_size=None, limit=1)
    r = bench_sweep_levels([2, 5], **kw)
    assert [x["in_flight"] for x in r["levels"]] == [2, 5] and r["cores"] >= 1
    for x in r["levels"]:
        assert x["episodes"] == 5 and x["successes"] == 5 and x["cpu_s_per_episode"] > 0
        lower = min(x["model_bound_episodes_per_minute"], x["cpu_bound_episodes_per_minute"])
        assert x["ratio_to_lower_bound"] == pytest.approx(x["episodes_per_minute"] / lower, abs=0.002)
        assert x["cpu_bound_episodes_per_minute"] == pytest.approx(
            x["cores"] * 60 / x["cpu_s_per_episode"], rel=0.01)
        assert x["call_latency_s_mean"] >= 0.02 and x["harness_s_per_episode"] is not None and x["cores_used"] > 0
    low, high = r["levels"]
    assert "mb_per_added_episode" not in low  # (the first level has none before it)
    assert high["mb_per_added_episode"] == pytest.approx((high["peak_rss_mb"] - low["peak_rss_mb"]) / 3, abs=0.01)
    r = bench_sweep_levels([2, 5], max_rss_mb=1.0, **kw)  # no process fits in 1 MB: stopped, the next not run
    first, second = r["levels"]
    assert "resident memory passed 1 MB" in first["stopped"] and "episodes_per_minute" not in first
    assert second["stopped"].startswith("not run: the level at 2 was stopped")
    with pytest.raises(QuarcError, match="distinct"):
        bench_sweep_levels([2, 2], **kw)


@pytest.mark.parametrize("text", ["0", "abc", "32,32", "32,,64", "32,-1", ""])
def test_the_sweep_levels_are_distinct_whole_numbers(text, capsys):
    from quarc.apps.cli import build_parser

    with pytest.raises(SystemExit) as e:
        build_parser().parse_args(["bench", "sweep", "--concurrency", text])
    err = capsys.readouterr().err.strip()
    assert e.value.code == 2 and len(err.splitlines()) == 1 and "--concurrency" in err, err
    assert build_parser().parse_args(["bench", "sweep", "--concurrency", "32,64,128,256"]).concurrency == [32, 64, 128, 256]


def test_the_processes_of_a_run_share_a_pause(tmp_path):
    c1, c2 = _Clock(), _Clock()
    wall = [1000.0]
    path = str(tmp_path / "pause")
    a = RateLimiter(clock=c1, sleep=c1.sleep, pause_file=path, wall=lambda: wall[0])
    b = RateLimiter(clock=c2, sleep=c2.sleep, pause_file=path, wall=lambda: wall[0])

    def sleep_b(d):  # b's waits move the shared wall clock
        c2.sleep(d)
        wall[0] += d

    b._sleep = sleep_b
    a.pause(5.0)  # a 429 in one process
    _acquire(b)  # the other waits for it
    assert c2.slept == [5.0]
    _acquire(b)
    assert c2.slept == [5.0]
