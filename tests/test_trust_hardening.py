"""Issue 27, as a hostile user would try it: one writer per run folder, every timeout a deadline
for the whole request, no secret in anything quarc writes or shows, and no file trusted after a
failed write. Real processes, real loopback sockets (tests/fake_openai.py), real ``ulimit -f``."""

from __future__ import annotations

import json
import os
import resource
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from fake_openai import FakeOpenAI, reference_answerer
from quarc.apps.cli import main
from quarc.eval.results import read_results
from quarc.planners.prompts import prompt_hash

TASK = "general_easy/1"
ROOT = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]),
       "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}


def _quarc(*argv) -> list[str]:
    return [sys.executable, "-m", "quarc", *map(str, argv)]


def _served_eval(url, out, *extra, seeds=(0, 1, 2, 3), planner="cot-sc-sa") -> list[str]:
    """``quarc eval`` of ``planner`` on one task, a few seeds, against the fake server at ``url``."""
    return _quarc("eval", "--tasks", "quarc", "--task", TASK, "--seeds", *seeds, "--planner", planner,
                  "--model", "fake-model", "--base-url", url, "--max-retries", "0", "--timeout", "20",
                  "--sim", "symbolic", "--image-size", "none", "--cache", "off", "--quiet", "--concurrency", "1",
                  "--out", out, *extra)


def _cli(argv, capsys):
    try:
        rc = main([str(a) for a in argv])
    except SystemExit as e:
        rc = e.code
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


def _wait_for(cond, timeout=60.0, what="the condition"):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if cond():
            return
        time.sleep(0.05)
    raise AssertionError(f"timed out waiting for {what}")


def _raw_lines(path: Path) -> list[bytes]:
    return [x for x in path.read_bytes().split(b"\n") if x.strip()]


@pytest.fixture(scope="module")
def task(builtin):
    return builtin.get(TASK)


# --- 1. a run folder has one writer ---------------------------------------------------------
def test_two_resumes_of_one_folder_at_once_the_second_is_refused(task, tmp_path):
    out = tmp_path / "run"
    with FakeOpenAI(reference_answerer(task), default="gate") as srv:  # the first run waits at its first call
        argv = _served_eval(srv.url, out, "--resume", planner="naive-llm")
        first = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV)
        try:
            _wait_for(lambda: srv.chat_requests or first.poll() is not None, what="the first run's first request")
            assert first.poll() is None, first.communicate()
            second = subprocess.run(argv, capture_output=True, text=True, timeout=120, env=ENV)
            srv.gate.set()
            _, err1 = first.communicate(timeout=300)
        finally:
            if first.poll() is None:
                first.kill()
    assert second.returncode == 2, second.stderr
    assert second.stderr.strip().count("\n") == 0 and "is in use by another quarc process" in second.stderr
    assert f"pid {first.pid}" in second.stderr
    assert first.returncode == 0, err1
    rows = read_results(out / "results.jsonl")
    assert len(_raw_lines(out / "results.jsonl")) == len(rows) == 4 and not rows.aside  # not 7 rows for 4
    for r in rows:  # the row that counts matches its trace
        trace = json.loads((out / r["trace"]).read_text())
        assert trace["seed"] == r["seed"] and trace["verdict"]["success"] == r["success"]
        assert len(trace["steps"]) == r["steps"]


def test_a_killed_writer_leaves_no_lock_and_resume_completes_the_run(task, tmp_path):
    out = tmp_path / "run"
    with FakeOpenAI(reference_answerer(task)) as srv:
        argv = _served_eval(srv.url, out, planner="naive-llm")
        first = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=ENV)
        try:
            _wait_for(lambda: (out / "results.jsonl").exists() and len(_raw_lines(out / "results.jsonl")) >= 1
                      or first.poll() is not None, what="a first row")
            srv.default = "gate"  # the next episode waits at a call: killed in the middle of the run
            _wait_for(lambda: "gate" in srv.behaviours or first.poll() is not None, what="a waiting call")
            assert first.poll() is None
        finally:
            first.send_signal(signal.SIGKILL)
            first.wait(timeout=30)
        assert (out / ".quarc-lock").exists()  # the file stays, the lock went with the process
        scratch = out / "traces" / ".naive-llm__general_easy__1__3.json.k3j4x9.tmp"  # a write the kill cut
        scratch.parent.mkdir(exist_ok=True)
        scratch.write_text('{"episode": ')
        srv.gate.set()
        r = subprocess.run([*argv, "--resume"], capture_output=True, text=True, timeout=300, env=ENV)
    assert r.returncode == 0, r.stderr
    rows = read_results(out / "results.jsonl")
    assert len(_raw_lines(out / "results.jsonl")) == 4 and sorted(x["seed"] for x in rows) == [0, 1, 2, 3] and all(x["success"] for x in rows)
    assert not scratch.exists()


def _hold_lock(folder: Path) -> subprocess.Popen:
    """Another process that holds ``folder``'s lock until it is killed."""
    code = ("import sys, time; from quarc.eval.lock import run_lock\n"
            "with run_lock(sys.argv[1], 'eval'):\n    print('held', flush=True); time.sleep(300)\n")
    p = subprocess.Popen([sys.executable, "-c", code, str(folder)], stdout=subprocess.PIPE, text=True, env=ENV)
    assert p.stdout.readline().strip() == "held"
    return p


def _snapshot(folder: Path) -> dict:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def test_every_writer_of_a_run_folder_is_refused_while_another_holds_it(tmp_path, capsys):
    out = tmp_path / "run"
    args = ["--tasks", "quarc", "--task", TASK, "--sim", "symbolic", "--image-size", "none", "--out", out]
    assert _cli(["eval", "--planner", "oracle", "--cache", "off", "--quiet", *args], capsys)[0] == 0
    holder = _hold_lock(out)
    before = _snapshot(out)
    try:
        for argv in (["eval", "--planner", "oracle", "--cache", "off", "--quiet", "--resume", *args],
                     ["report", out]):
            rc, _, err = _cli(argv, capsys)
            assert rc == 2 and "is in use by another quarc process" in err and err.count("\n") == 1, (argv, err)
        for argv in (["eval", "--planner", "oracle", "--cache", "off", "--quiet", "--resume", "--serve", "--port", "0",
                      *args],
                     ["play", "--task", TASK, "--sim", "symbolic", "--image-size", "none", "--out", out, "--resume",
                      "--port", "0"]):
            r = subprocess.run(_quarc(*argv), capture_output=True, text=True, timeout=60, env=ENV)
            assert r.returncode == 2 and "is in use by another quarc process" in r.stderr, (argv, r.stderr)
            assert "serving" not in r.stdout and "play at" not in r.stdout  # refused before a port was taken
        assert _snapshot(out) == before  # nothing written while another process holds the folder
    finally:
        holder.kill()
        holder.wait(timeout=30)
    rc, _, err = _cli(["report", out], capsys)
    assert rc == 0, err


def test_a_refused_folder_is_left_as_it_was(tmp_path, capsys):
    """The lock's file is made only in a folder the run may write into."""
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("keep me")
    rc, _, err = _cli(["eval", "--planner", "oracle", "--sim", "symbolic", "--image-size", "none", "--cache", "off",
                       "--task", TASK, "--out", mine], capsys)
    assert rc == 2 and "is not empty" in err
    assert [p.name for p in mine.iterdir()] == ["notes.txt"]


# --- 2. every timeout bounds the whole request ----------------------------------------------
@pytest.mark.parametrize("trickle", ["trickle:0.5", "trickle-body:0.5", "trickle-forever:0.5"])
def test_a_trickling_server_is_cut_off_at_the_deadline(task, trickle):
    from quarc.models import create
    from quarc.models.base import Message, ModelUnavailable

    with FakeOpenAI(reference_answerer(task), default=trickle) as srv:
        m = create("fake-model", base_url=srv.url, timeout=2, max_retries=0)
        m.client()  # the client's import is not the request
        t0 = time.monotonic()
        with pytest.raises(ModelUnavailable, match="within 2 s"):
            m.complete([Message("user", "Iteration 1:")])
        took = time.monotonic() - t0
    assert 1.9 <= took < 3.5, took


def test_eval_against_a_trickling_server_ends_in_an_error_row_near_the_deadline(task, tmp_path, capsys):
    out = tmp_path / "run"
    with FakeOpenAI(reference_answerer(task), default="trickle-body:0.5") as srv:
        t0 = time.monotonic()
        rc, stdout, err = _cli(["eval", "--tasks", "quarc", "--task", TASK, "--planner", "naive-llm", "--model",
                                "fake-model", "--base-url", srv.url, "--timeout", "2", "--max-retries", "0",
                                "--sim", "symbolic", "--image-size", "none", "--cache", "off", "--quiet",
                                "--out", out], capsys)
        took = time.monotonic() - t0
    rows = read_results(out / "results.jsonl")
    assert rc == 1 and len(rows) == 1, err
    assert rows[0]["error_kind"] == "unavailable" and "within 2 s" in rows[0]["error"] and rows[0]["plan"] == []
    assert took < 15, took  # one 2 s deadline and the run's own cost, not a trickled answer


@pytest.mark.parametrize("where", ["models", "chat"])
def test_models_check_is_bounded_by_its_timeout(task, where, capsys):
    kw = {"models_behaviour": "trickle-body:0.5"} if where == "models" else {"default": "trickle:0.5"}
    with FakeOpenAI(reference_answerer(task), **kw) as srv:
        t0 = time.monotonic()
        rc, stdout, err = _cli(["models", "check", "--model", "fake-model", "--base-url", srv.url, "--timeout", "2",
                                "--max-retries", "0"], capsys)
        took = time.monotonic() - t0
    assert rc == 2 and "within 2 s" in err and err.strip().splitlines()[-1].startswith("quarc: error:"), err
    assert took < 4.5, took


def test_a_child_that_never_says_it_listens_holds_no_one_past_the_deadline():
    """The reference server's client (``quarc bench sweep``) waits for its first line with a deadline."""
    from quarc.apps.bench_sweep import first_line

    p = subprocess.Popen([sys.executable, "-c", "import sys, time; sys.stdout.write('listen'); sys.stdout.flush(); "
                          "time.sleep(60)"], stdout=subprocess.PIPE)
    try:
        t0 = time.monotonic()
        assert first_line(p.stdout, 1.0) == "listen"
        assert time.monotonic() - t0 < 2.0
    finally:
        p.kill()
        p.wait(timeout=10)


# --- 4. secrets never written ---------------------------------------------------------------
PASSWORD = "Pw7secretPASS"
QUERY_KEY = "qk9SECRETquery"
TOKEN = "tok4SECRETbody"
ENV_KEY = "sk-envSECRET0123456789abcdefXYZ"
SECRETS = (PASSWORD, QUERY_KEY, TOKEN, ENV_KEY, f"user:{PASSWORD}",
           __import__("base64").b64encode(f"user:{PASSWORD}".encode()).decode())  # as a Basic header holds it


def _leaks(text: str | bytes) -> list[str]:
    data = text.encode() if isinstance(text, str) else text
    return [s for s in SECRETS if s.encode() in data]


def test_no_secret_reaches_anything_a_run_writes_or_shows(task, tmp_path):
    out = tmp_path / "run"
    cache = tmp_path / "cache" / "models.sqlite"
    env = {**ENV, "MY_PROVIDER_KEY": ENV_KEY}
    with FakeOpenAI(reference_answerer(task)) as srv:
        url = srv.url.replace("http://", f"http://user:{PASSWORD}@") + f"?api_key={QUERY_KEY}&mode=fast"
        srv.push("500")  # one episode ends in an error row (its message names the server)
        argv = _quarc("eval", "--tasks", "quarc", "--task", TASK, "--seeds", 0, 1, "--planner", "cot-sc-sa",
                      "--model", "fake-model", "--base-url", url, "--api-key-env", "MY_PROVIDER_KEY",
                      "--model-option", json.dumps({"session_token": TOKEN, "n": 1}).join(["extra_body=", ""]),
                      "--max-retries", "0", "--sim", "symbolic", "--image-size", "none", "--cache", "readwrite",
                      "--cache-path", cache, "--concurrency", "1", "--out", out)
        runs = [subprocess.run(argv, capture_output=True, text=True, timeout=300, env=env)]
        runs.append(subprocess.run([*argv, "--resume", "--retry-errors"], capture_output=True, text=True,
                                   timeout=300, env=env))
        runs.append(subprocess.run(_quarc("report", out), capture_output=True, text=True, timeout=120, env=env))
        runs.append(subprocess.run(_quarc("models", "check", "--model", "fake-model", "--base-url", url,
                                          "--api-key-env", "MY_PROVIDER_KEY", "--max-retries", "0"),
                                   capture_output=True, text=True, timeout=120, env=env))
        srv.push("401")  # a server that echoes the key it was sent
        runs.append(subprocess.run(_quarc("models", "check", "--model", "fake-model", "--base-url", url,
                                          "--api-key-env", "MY_PROVIDER_KEY", "--max-retries", "0"),
                                   capture_output=True, text=True, timeout=120, env=env))
        sent = [r for r in srv.chat_requests]
    assert [r.returncode for r in runs] == [1, 0, 0, 0, 2], [r.stderr for r in runs]
    assert any(QUERY_KEY in r["path"] for r in sent)  # the credentials were used...
    rows = read_results(out / "results.jsonl")
    assert len(rows) == 2 and all(r["success"] for r in rows)
    files = [p for p in [*out.rglob("*"), *cache.parent.rglob("*")] if p.is_file()]
    assert any(p.name == "config.json" for p in files) and any(p.suffix == ".html" for p in files)
    for p in files:  # ...and are nowhere in what the runs wrote
        assert not _leaks(p.read_bytes()), p
    for r in runs:
        assert not _leaks(r.stdout + r.stderr), r.args
    cfg = json.loads((out / "config.json").read_text())["config"]
    assert cfg["base_url"].startswith("http://127.0.0.1:") and "api_key=***" in cfg["base_url"]
    assert cfg["model_options"]["extra_body"] == {"session_token": "***", "n": 1}


def test_options_are_recorded_without_their_secrets_and_writers_guard_the_rest(tmp_path):
    from quarc.eval.runner import EvalConfig, public_record
    from quarc.files import write_atomic
    from quarc.secrets import public_options

    opts = {"extra_body": {"headers": {"Authorization": "Bearer abcdefgh1234", "X-Trace": "ok"}, "n": 2},
            "max_tokens_field": "max_tokens", "key_env": "MY_KEY", "client_secret": "cs-SECRET-0099",
            "proxy": "https://bob:hunter2hunter@proxy.example/?token=tq-SECRET-77&region=eu"}
    pub = public_options(opts)
    assert pub["extra_body"] == {"headers": {"Authorization": "***", "X-Trace": "ok"}, "n": 2}
    assert pub["max_tokens_field"] == "max_tokens" and pub["key_env"] == "MY_KEY" and pub["client_secret"] == "***"
    assert pub["proxy"] == "https://proxy.example?token=***&region=eu"
    assert public_options(pub) == pub  # idempotent
    rec = public_record({"base_url": "http://u:s3cr3tpass@h:8/v1?sig=SIGvalue99", "model_options": opts})
    assert rec["base_url"] == "http://h:8/v1?sig=***"
    ident = EvalConfig(base_url="http://u:OTHERpass1@h:8/v1?sig=SIGvalue99").identity()
    assert ident["base_url"] == rec["base_url"]  # a resume with new credentials is the same run
    # the last guard: a remembered secret that reached a writer by another path is written as ***
    p = write_atomic(tmp_path / "x.txt", "trace: hunter2hunter, tq-SECRET-77, SIGvalue99, Bearer abcdefgh1234")
    assert p.read_text() == "trace: ***, ***, ***, ***"


# --- 6. a failed write is never trusted later -----------------------------------------------
def _limit(nbytes: int):
    def preexec():
        resource.setrlimit(resource.RLIMIT_FSIZE, (nbytes, nbytes))
    return preexec


def _whole(folder: Path) -> None:
    """Every file of the run folder is whole: JSON parses, prompts match their hash, no temp file."""
    for p in folder.rglob("*"):
        if not p.is_file():
            continue
        name = p.name
        assert not (name.startswith(".") and name.endswith(".tmp")) and ".tmp" not in name, p
        if p.suffix == ".json":
            json.loads(p.read_text())
        elif p.suffix == ".jsonl":
            data = p.read_bytes()
            assert not data or data.endswith(b"\n"), p
            for line in data.splitlines():
                json.loads(line)
        elif p.parent.name == "prompts":
            assert prompt_hash(p.read_text()) == p.stem, f"{p} is cut ({p.stat().st_size} bytes)"
        elif p.suffix == ".html":
            assert p.read_text().rstrip().endswith("</html>"), p


def test_a_failed_write_leaves_whole_files_and_resume_trusts_no_cut_one(task, tmp_path):
    out = tmp_path / "run"
    with FakeOpenAI(reference_answerer(task)) as srv:
        argv = _served_eval(srv.url, out, seeds=(0, 1), planner="naive-llm")
        cut = subprocess.run(argv, capture_output=True, text=True, timeout=300, env=ENV, preexec_fn=_limit(3072))
        assert cut.returncode == 2 and cut.stderr.strip().splitlines()[-1].startswith("quarc: error: File too large")
        assert "Traceback" not in cut.stderr, cut.stderr
        _whole(out)  # what the failed writes left: whole files, or none
        r = subprocess.run([*argv, "--resume", "--retry-errors"], capture_output=True, text=True, timeout=300, env=ENV)
        assert r.returncode == 0, r.stderr
        _whole(out)
        rows = read_results(out / "results.jsonl")
        assert len(rows) == 2 and all(x["success"] for x in rows)
        # the case: prompts/<hash>.txt cut at 3072 bytes by an earlier failed write (of a
        # version without whole-file writes), and an episode to rerun: resume writes it again
        again = tmp_path / "again"
        srv.push("500")
        argv = _served_eval(srv.url, again, seeds=(0, 1), planner="naive-llm")
        assert subprocess.run(argv, capture_output=True, timeout=300, env=ENV).returncode == 1
        (prompt,) = (again / "prompts").glob("*.txt")
        size = prompt.stat().st_size
        prompt.write_bytes(prompt.read_bytes()[:3072])
        r = subprocess.run([*argv, "--resume", "--retry-errors"], capture_output=True, text=True, timeout=300, env=ENV)
    assert r.returncode == 0, r.stderr
    assert prompt.stat().st_size == size and prompt_hash(prompt.read_text()) == prompt.stem
    _whole(again)


def test_a_content_addressed_file_that_was_cut_is_not_trusted(tmp_path):
    from quarc.files import write_content_addressed

    p = tmp_path / "prompts" / "abc.txt"
    text = "x" * 5215
    p.parent.mkdir()
    p.write_text(text[:3072])  # what a failed write left
    assert write_content_addressed(p, text) and p.read_text() == text
    assert not write_content_addressed(p, text)  # whole: kept as it is


_WRITER = """
import json, os, resource, sys
from pathlib import Path
from quarc.eval.results import ResultsWriter
from quarc.files import write_atomic
row, folder = json.loads(sys.argv[1]), Path(sys.argv[2])
(folder / "old.json").write_text('{"old": true}')
resource.setrlimit(resource.RLIMIT_FSIZE, (4000, 4000))
try:
    write_atomic(folder / "old.json", json.dumps({"new": "y" * 10000}))
except OSError as e:
    print("atomic:", e.strerror)
w = ResultsWriter(folder / "results.jsonl")
try:
    for seed in range(1000):
        w.write({**row, "seed": seed})
except OSError as e:
    print("rows:", e.strerror)
"""


def test_a_write_past_the_file_size_limit_leaves_whole_files(tmp_path, capsys):
    src = tmp_path / "src"
    assert _cli(["eval", "--planner", "oracle", "--sim", "symbolic", "--image-size", "none", "--cache", "off",
                 "--quiet", "--task", TASK, "--out", src], capsys)[0] == 0
    row = read_results(src / "results.jsonl")[0]
    folder = tmp_path / "limited"
    folder.mkdir()
    r = subprocess.run([sys.executable, "-c", _WRITER, json.dumps(row), str(folder)], capture_output=True, text=True,
                       timeout=60, env=ENV)
    assert r.returncode == 0, r.stderr
    assert r.stdout.splitlines() == ["atomic: File too large", "rows: File too large"]
    assert json.loads((folder / "old.json").read_text()) == {"old": True}  # the old file, not a cut new one
    data = (folder / "results.jsonl").read_bytes()
    assert data.endswith(b"\n")  # no torn last line: the short write was cut back
    rows = read_results(folder / "results.jsonl")
    assert not rows.aside and len(rows) == data.count(b"\n") > 1
    assert sorted(p.name for p in folder.iterdir()) == ["old.json", "results.jsonl"]  # no temporary file left


def test_bench_files_measures_the_lock_and_the_writers(capsys):
    rc, out, _ = _cli(["bench", "files", "--repeats", "3"], capsys)
    res = json.loads(out)
    assert rc == 0 and res["repeats"] == 3
    assert all(res[k] > 0 for k in ("lock_acquire_release_us", "trace_20kB_atomic_us", "row_append_whole_fsync_us"))


def test_a_short_password_leaves_its_url_but_is_not_scrubbed_from_every_text(tmp_path):
    from quarc.files import write_atomic
    from quarc.secrets import public_url

    assert public_url("http://bob:user@h/v1") == "http://h/v1"  # taken out of the URL...
    p = write_atomic(tmp_path / "t.json", '{"role": "user"}')
    assert p.read_text() == '{"role": "user"}'  # ...but a word of a trace stays a word


@pytest.mark.parametrize("option", ["extra_body=sk-thisisasecret1234", "timeout=sk-thisisasecret1234"])
def test_a_mistyped_model_option_is_refused_without_echoing_its_value(tmp_path, capsys, option):
    """A credential given to the wrong option (a string where a dictionary or a number belongs) is
    refused with one line that names the option and the value's type, never the value."""
    rc = main(["eval", "--planner", "cot", "--model", "gpt-4o", "--base-url", "http://127.0.0.1:9/v1",
               "--model-option", option, "--sim", "symbolic", "--out", str(tmp_path / "run")])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and option.split("=")[0] in err
    assert "thisisasecret" not in err and "type str" in err
    assert not (tmp_path / "run").exists()
