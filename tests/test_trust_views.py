"""What a run shows: names made from ids are escaped and one-to-one (issue 27, class 3), small
ones (class 9), and an error is never shown as a failure (class 10)."""

from __future__ import annotations

import copy
import io
import json
import re
import subprocess
import sys
import urllib.error
import urllib.request
import warnings
from html.parser import HTMLParser
from pathlib import Path

import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from quarc.eval.progress import Progress
from quarc.eval.results import EpisodeKey, file_id, read_results
from quarc.eval.runner import EvalConfig, run_eval

from test_trust_tasks import V1_TASK

HOSTILE = '"><img src=x onerror=alert(1)>'
#: Task numbers (v1 keys) that make hostile or colliding ids: ``x__1`` and ``x/1`` shared one
#: file name when ``/`` was written ``__``.
INDICES = [HOSTILE, "x__1", "x/1", "../../escape", "é 1", "a" * 180]


class _Tags(HTMLParser):
    """Every start tag of a page with its attributes (what a browser would build)."""

    def __init__(self):
        super().__init__()
        self.tags: list[tuple[str, dict]] = []

    def handle_starttag(self, tag, attrs):
        self.tags.append((tag, dict(attrs)))


def tags(html: str) -> list[tuple[str, dict]]:
    p = _Tags()
    p.feed(html)
    return p.tags


def _no_injected_markup(html: str) -> None:
    for tag, attrs in tags(html):
        assert not any(k.startswith("on") for k in attrs), (tag, attrs)  # no event handler attribute
        assert attrs.get("src") != "x", (tag, attrs)
    assert "<img src=x" not in html


@pytest.fixture(scope="module")
def hostile(tmp_path_factory):
    base = tmp_path_factory.mktemp("hostile")
    src = base / "tasks.yaml"
    src.write_text(yaml.safe_dump({"general_easy": {i: copy.deepcopy(V1_TASK) for i in INDICES}}), "utf-8")
    out = base / "run"
    cfg = EvalConfig(tasks=str(src), planners=["oracle"], sim="symbolic", image_size=None, out=str(out),
                     progress=False, cache="off")
    run_eval(cfg, log=lambda m: None)
    return out


# --- class 3: names made from ids -----------------------------------------------------------------------
def test_every_task_of_hostile_ids_has_its_own_trace_and_page(hostile):
    rows = read_results(hostile / "results.jsonl")
    assert sorted(r["task"] for r in rows) == sorted(f"general_easy/{i}" for i in INDICES)
    traces = [r["trace"] for r in rows]
    assert len(set(traces)) == len(traces)  # "x__1" and "x/1" shared one trace
    for r in rows:
        p = hostile / r["trace"]
        assert p.parent == hostile / "traces" and p.is_file()
        assert json.loads(p.read_text("utf-8"))["task"] == r["task"]  # each trace is its own episode's
    pages = sorted((hostile / "episodes").iterdir())
    assert len(pages) == len(rows) and all(p.parent == hostile / "episodes" for p in pages)
    assert not (hostile.parent / "escape.html").exists() and not list(hostile.parent.glob("*escape*"))


def test_report_html_holds_no_markup_from_an_id_and_links_every_page(hostile):
    html = (hostile / "report.html").read_text("utf-8")
    _no_injected_markup(html)
    links = [a["href"] for t, a in tags(html) if t == "a" and a.get("href", "").startswith("episodes/")]
    assert len(links) == len(INDICES)
    for link in links:  # each link, URL-decoded, names a page that exists
        assert (hostile / urllib.request.url2pathname(link)).is_file(), link
    for page in (hostile / "episodes").iterdir():
        _no_injected_markup(page.read_text("utf-8"))


def test_report_pages_send_a_content_security_policy(hostile):
    from quarc.eval.report import CSP

    for p in [hostile / "report.html", *(hostile / "episodes").iterdir()]:
        metas = [a for t, a in tags(p.read_text("utf-8")) if t == "meta" and a.get("http-equiv")]
        assert metas and metas[0]["http-equiv"] == "Content-Security-Policy" and metas[0]["content"] == CSP
    assert "'unsafe-inline'" not in CSP.split("script-src")[1].split(";")[0]  # no inline script but its own


def test_the_report_script_is_the_one_the_policy_allows(hostile):
    import base64
    import hashlib

    from quarc.eval import report

    for p in [hostile / "report.html", next((hostile / "episodes").iterdir())]:
        scripts = re.findall(r"<script>(.*?)</script>", p.read_text("utf-8"), re.S)
        assert len(scripts) == 1  # the app's script, inlined (the stepper)
        digest = base64.b64encode(hashlib.sha256(scripts[0].encode()).digest()).decode()
        assert f"'sha256-{digest}'" in report.CSP


@settings(max_examples=200, deadline=None)
@given(st.lists(st.text(max_size=8), min_size=1, max_size=4).map("/".join),
       st.lists(st.text(max_size=8), min_size=1, max_size=4).map("/".join))
def test_property_file_names_are_one_to_one_and_safe(a, b):
    fa, fb = file_id(a), file_id(b)
    assert (fa == fb) == (a == b)
    for f in (fa, fb):
        assert f and "/" not in f and "\x00" not in f and f not in (".", "..") and not f.startswith(".")
        assert len(f.encode()) <= 200 and f.isascii()


def test_file_names_of_plain_ids_are_as_runs_always_named_them():
    assert EpisodeKey("oracle", "general_easy/1", 0).fid == "oracle__general_easy__1__0"
    assert EpisodeKey("cot-sc-sa", "spatial_relationship/30", 12).fid == "cot-sc-sa__spatial_relationship__30__12"
    assert file_id("r/x__1/0") != file_id("r/x/1/0")
    assert len({file_id("r/" + "a" * 300 + c) for c in "bc"}) == 2  # cut names end with the id's hash


def test_the_web_app_links_hostile_ids_escaped(hostile):
    pytest.importorskip("starlette")
    pytest.importorskip("jinja2")
    from quarc.apps.web.app import create_app
    from quarc.apps.web.server import Server, bind, url_of

    sock = bind("127.0.0.1", 0)
    server = Server(create_app(hostile.parent), sock).start()
    try:
        base = url_of(sock)
        html = urllib.request.urlopen(base + "runs/run/?part=finished", timeout=30).read().decode()
        _no_injected_markup(html)
        links = [a["href"] for t, a in tags(html) if t == "a" and "/episodes/" in a.get("href", "")]
        assert len(links) == len(INDICES)
        for link in links:  # every link opens its own episode
            page = urllib.request.urlopen(base.rstrip("/") + link, timeout=30).read().decode()
            _no_injected_markup(page)
            assert "Verdict" in page
    finally:
        server.stop()


# --- class 9: small ones ----------------------------------------------------------------------------------
def test_gym_step_after_close_raises_reset_needed():
    gym = pytest.importorskip("gymnasium")
    from gymnasium import error

    import quarc.gym  # noqa: F401  (registers the env)

    env = gym.make("quarc/QuARC-v0", tasks="quarc", sim="symbolic").unwrapped
    env.reset(seed=0)
    env.step(0)
    env.close()
    with pytest.raises(error.ResetNeeded):
        env.step(0)
    env.reset(seed=1)  # a reset after close starts anew
    env.step(0)
    env.close()
    env.close()  # twice is harmless


def _serve(host: str, tmp_path):
    return subprocess.Popen([sys.executable, "-m", "quarc", "serve", str(tmp_path), "--host", host, "--port", "0"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


@pytest.mark.parametrize("host", ["127.0.0.2", "127.1.2.3"])
def test_serve_on_any_loopback_address_answers_on_it(tmp_path, host):
    """It printed its URL, then answered every request there with 400 Invalid host header."""
    pytest.importorskip("uvicorn")
    p = _serve(host, tmp_path)
    try:
        line = p.stdout.readline()
        m = re.search(r"(http://[\d.]+:\d+)/", line)
        assert m, line + p.stderr.read()
        with urllib.request.urlopen(m.group(1) + "/", timeout=30) as r:
            assert r.status == 200
        req = urllib.request.Request(m.group(1) + "/", headers={"Host": "evil.example"})
        with pytest.raises(urllib.error.HTTPError) as e:
            urllib.request.urlopen(req, timeout=30)
        assert e.value.code == 400  # other names are still refused
    finally:
        p.terminate()
        p.wait(timeout=30)


def test_report_of_a_run_without_valid_rows_prints_no_warning(tmp_path):
    pytest.importorskip("matplotlib")
    from quarc.eval.summary import write_outputs

    cfg = EvalConfig(tasks="quarc", planners=["oracle"], sim="symbolic", image_size=None, out=str(tmp_path),
                     progress=False, cache="off")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        s = write_outputs(cfg, [], tmp_path, log=lambda m: None)
    assert s["plots"] == [] and (tmp_path / "report.html").is_file()


def test_the_report_command_on_a_run_of_errors_only_is_quiet(tmp_path):
    pytest.importorskip("matplotlib")
    out = _errored_run(tmp_path)
    r = subprocess.run([sys.executable, "-W", "default", "-m", "quarc", "report", str(out)], capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 1 and "ended in errors" in r.stderr  # (the run did not do all it was asked)
    assert "Warning" not in r.stderr and "warn" not in r.stderr.lower(), r.stderr


def test_the_report_command_on_a_run_of_corrupt_rows_only_prints_no_warning(tmp_path):
    pytest.importorskip("matplotlib")
    out = _errored_run(tmp_path)
    (out / "results.jsonl").write_text('{"torn": \n', "utf-8")
    r = subprocess.run([sys.executable, "-W", "default", "-m", "quarc", "report", str(out)], capture_output=True,
                       text=True, timeout=120)
    assert "Warning" not in r.stderr and "legend" not in r.stderr, r.stderr
    assert (out / "report.html").is_file()


@pytest.mark.parametrize("name", ["$x_$", "_hidden"])
def test_planner_names_are_plot_labels_as_written(tmp_path, name):
    """A planner (a plugin's) named ``$x_$`` crashed the plots (a formula that does not parse);
    one named ``_hidden`` was left out of the legend with a warning."""
    pytest.importorskip("matplotlib")
    from quarc.eval.plots import plot_all

    row = {"planner": name, "task": "general_easy/1", "category": "general_easy", "steps": 2, "model_calls": 3}
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert plot_all({name: {"Average": {"rate": 50.0}}}, [row], tmp_path) == ["success_by_category.png",
                                                                                 "calls_per_step.png"]


# --- class 10: an error is never a failure --------------------------------------------------------------------
class _Broken:
    name = "broken-27"
    needs_model = False
    uses_image = False
    needs_person = False
    run_settings = ()

    def reset(self, task):
        raise ConnectionError("model server at 127.0.0.1:9 refused the connection")


def _errored_run(tmp_path) -> Path:
    from quarc.planners import registry

    registry.register("broken-27", _Broken)
    out = tmp_path / "errors"
    try:
        run_eval(EvalConfig(tasks="quarc", planners=["broken-27"], task_ids=["general_easy/1"], sim="symbolic",
                            image_size=None, out=str(out), progress=False, cache="off"), log=lambda m: None)
    finally:
        registry.PLANNERS.unregister("broken-27")
    return out


ERROR_ROW = {"planner": "p", "task": "general_easy/1", "success": False, "error": "server gone", "model_calls": 0,
             "tokens": 0}


def test_the_progress_line_shows_an_error_as_an_error():
    """It said ``FAIL ... success 0/1 (0.0%)``."""
    s = io.StringIO()
    p = Progress(2, stream=s)
    p.update(ERROR_ROW)
    first = s.getvalue()
    assert first.startswith("ERR ") and "success 0/0 (1 error)" in first and "0.0%" not in first
    p.update(dict(ERROR_ROW, error=None, success=True))
    assert "success 1/1 (100.0%) (1 error)" in s.getvalue().splitlines()[-1]
    assert Progress(3, done_rows=[ERROR_ROW, dict(ERROR_ROW, error=None)], enabled=False).line().count("0/1 (0.0%) (1 error)")


def test_report_html_shows_an_errored_episode_as_an_error(tmp_path):
    out = _errored_run(tmp_path)
    html = (out / "report.html").read_text("utf-8")
    row = re.search(r'<table id="episodes">.*?</tr>\s*<tr[^>]*>(.*?)</tr>', html, re.S).group(1)
    assert '<span class="error">error</span>' in row and "failure" not in row
    for page in (out / "episodes").iterdir():
        assert "failure" not in page.read_text("utf-8")


def test_the_web_app_shows_errors_as_errors(tmp_path):
    pytest.importorskip("starlette")
    from quarc.apps.web.app import create_app
    from quarc.apps.web.runs import Run
    from quarc.apps.web.server import Server, bind, url_of

    out = _errored_run(tmp_path)
    prog = Run("errors", out).progress()
    assert prog["rate"] is None and prog["errors"] == 1 and prog["scored"] == 0
    sock = bind("127.0.0.1", 0)
    server = Server(create_app(tmp_path), sock).start()
    try:
        base = url_of(sock).rstrip("/")
        runs = urllib.request.urlopen(base + "/", timeout=30).read().decode()
        row = re.search(r'<tr data-run="errors">(.*?)</tr>', runs, re.S).group(1)
        assert "0.0%" not in row and "(0/1)" not in row and "1 error" in row
        finished = urllib.request.urlopen(base + "/runs/errors/?part=finished", timeout=30).read().decode()
        assert '<span class="error">error</span>' in finished and ">failure<" not in finished
        live = urllib.request.urlopen(base + "/runs/errors/?part=live", timeout=30).read().decode()
        assert "1 error" in live
    finally:
        server.stop()


def test_compare_counts_an_errored_pair_apart():
    from quarc.apps.web.compare import compare_rows, tally

    ok = {"task": "general_easy/1", "seed": 0, "category": "Semantic Reasoning", "success": True, "plan": ["DONE"]}
    bad = dict(ok, success=False, error="server gone", plan=[])
    pairs, _, _ = compare_rows([ok, dict(ok, task="general_easy/2")], [bad, dict(ok, task="general_easy/2", success=False)])
    t = tally(pairs)
    assert t["error"] == 1 and t["only A"] == 1 and t["neither"] == 0
