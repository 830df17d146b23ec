"""Integration: a real OpenAI-compatible server on loopback (llama-cpp-python's, with the Gemma
GGUF), called through the OpenAI backend; a planner closed loop through it. No mocked HTTP.

The server is one subprocess for this module, bound to 127.0.0.1 on a free port, stopped when
the module's tests are done (so it never runs beside another model process).
"""

import importlib.util
import json
import os
import socket
import subprocess
import sys
import time
import urllib.request

import pytest

# (find_spec, not import: llama.cpp must not load before quarc.models sets OMP_WAIT_POLICY)
if importlib.util.find_spec("llama_cpp") is None or importlib.util.find_spec("uvicorn") is None:
    pytest.skip("llama-cpp-python[server] is not installed", allow_module_level=True)
if importlib.util.find_spec("openai") is None:
    pytest.skip("the openai client is not installed", allow_module_level=True)

from quarc.eval.episode import run_episode  # noqa: E402
from quarc.models import create  # noqa: E402
from quarc.models.base import GenerationParams, Message  # noqa: E402
from quarc.models.cache import CachedModel  # noqa: E402
from quarc.planners import create as planner  # noqa: E402

ALIAS = "gemma-3-270m"
STARTUP_S = 120


def _free_port() -> int:
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


@pytest.fixture(scope="module")
def llama_server(tmp_path_factory):
    from quarc.models.local import cpu_count, gemma_path, unload_all

    unload_all()  # no embedded model beside the server
    gguf = gemma_path()
    port = _free_port()
    log = tmp_path_factory.mktemp("llama-server") / "server.log"
    cmd = [sys.executable, "-m", "llama_cpp.server", "--model", str(gguf), "--model_alias", ALIAS,
           "--chat_format", "gemma", "--host", "127.0.0.1", "--port", str(port), "--n_ctx", "4096",
           "--n_threads", str(cpu_count()), "--n_threads_batch", str(cpu_count()), "--verbose", "False"]
    with log.open("wb") as out:
        proc = subprocess.Popen(cmd, stdout=out, stderr=subprocess.STDOUT, env={"OMP_WAIT_POLICY": "PASSIVE", **os.environ, "PYTHONUNBUFFERED": "1"})
    url = f"http://127.0.0.1:{port}/v1"
    t0 = time.monotonic()
    try:
        while True:
            if proc.poll() is not None:
                pytest.fail(f"llama.cpp server exited with {proc.returncode}: {log.read_text()[-2000:]}")
            try:
                with urllib.request.urlopen(f"{url}/models", timeout=2) as r:
                    if r.status == 200:
                        break
            except OSError:
                pass
            if time.monotonic() - t0 > STARTUP_S:
                pytest.fail(f"llama.cpp server not up after {STARTUP_S} s: {log.read_text()[-2000:]}")
            time.sleep(0.25)
        yield {"url": url, "startup_s": time.monotonic() - t0, "log": log}
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=15)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=10)


@pytest.fixture(scope="module")
def served(llama_server):
    return create(ALIAS, base_url=llama_server["url"], timeout=600, max_retries=1)


def test_the_server_answers_through_the_openai_backend(served, monkeypatch):
    monkeypatch.delenv("OPENAI_API_KEY", raising=False)
    assert ALIAS in served.check()
    assert served.capabilities.vision is False and served.system_role is False  # from the capabilities table
    c = served.complete([Message("system", "You answer briefly."), Message("user", "Name a colour.")],
                        GenerationParams(temperature=0, max_tokens=12, seed=0))
    assert isinstance(c.text, str) and c.completion_tokens > 0 and c.prompt_tokens > 5
    assert c.cost_usd is None and c.model == ALIAS and c.latency_s > 0 and c.retries == 0
    again = served.complete([Message("system", "You answer briefly."), Message("user", "Name a colour.")],
                            GenerationParams(temperature=0, max_tokens=12, seed=0))
    assert again.text == c.text  # deterministic at temperature 0


def test_grammar_and_schema_constraints_on_the_server(served):
    c = served.complete([Message("user", "Is the sky blue? Answer yes or no.")],
                        GenerationParams(max_tokens=4, constraint={"grammar": 'root ::= "yes" | "no"'}))
    assert c.text in ("yes", "no") and c.meta["constraint"] == "grammar"
    schema = {"type": "object", "properties": {"colour": {"type": "string", "enum": ["red", "blue"]}},
              "required": ["colour"]}
    m = create(ALIAS, base_url=served.base_url, json_schema_style="llama.cpp", max_retries=1)
    c = m.complete([Message("user", "Pick a colour, as JSON.")], GenerationParams(max_tokens=24, constraint={"json_schema": schema}))
    assert json.loads(c.text)["colour"] in ("red", "blue")


def test_images_are_dropped_for_the_text_only_model(served):
    png = b"\x89PNG\r\n\x1a\n" + b"\x00" * 16
    c = served.complete([Message("user", "Describe the image.", (png,))], GenerationParams(max_tokens=4))
    assert c.images_dropped == 1


def test_a_planner_closed_loop_through_the_server(served, builtin, tmp_path):
    task = builtin.get("general_easy/1")
    model = CachedModel(served, tmp_path / "models.sqlite", "readwrite")
    t0 = time.perf_counter()
    ep = run_episode(task, planner("cot-sc-sa", model=model, constrain=True, max_tokens=64), step_limit=3)
    wall = time.perf_counter() - t0
    assert ep.steps and ep.model_calls >= 1 and ep.tokens > 0, ep.error
    assert ep.error is None, ep.error
    calls = [c for s in ep.steps for c in s.trace["calls"]]
    assert calls and all(c["prompt_tokens"] > 1000 for c in calls)  # the whole system prompt reached the model
    assert all(c["parsed"]["skills"] for c in calls if c["purpose"] == "plan")  # the grammar makes it readable
    assert isinstance(ep.verdict.success, bool) and ep.verdict.reasons is not None
    print(f"\nclosed loop through the server: {ep.model_calls} calls, {ep.tokens} tokens, {wall:.1f} s, "
          f"plan {ep.plan}, success {ep.verdict.success}")
    # the same episode again from the cache: no call reaches the server, same plan and verdict
    again_model = CachedModel(served, tmp_path / "models.sqlite", "readwrite")
    again = run_episode(task, planner("cot-sc-sa", model=again_model, constrain=True, max_tokens=64), step_limit=3)
    assert again_model.calls == 0 and again.plan == ep.plan and again.verdict == ep.verdict
