"""The OpenAI-compatible backend against a local server that misbehaves on purpose.

Every fault either succeeds after a retry or ends that episode as a recorded failure; the next
episode still runs; with the cache, what was answered before a failure is not asked again.
No mocked HTTP: real sockets on 127.0.0.1, the official client, real episodes.
"""

import json
import logging

import pytest

from fake_openai import FakeOpenAI, reference_answerer
from quarc.eval.episode import run_episode
from quarc.models import create
from quarc.models.base import GenerationParams, Message, ModelResponseError, ModelUnavailable
from quarc.models.cache import CachedModel
from quarc.planners import create as planner

TASK_ID = "general_easy/1"


@pytest.fixture(scope="module")
def task(builtin):
    return builtin.get(TASK_ID)


@pytest.fixture
def server(task):
    with FakeOpenAI(reference_answerer(task)) as s:
        yield s


class Clock:
    """A fake sleep: records the waits instead of sleeping."""

    def __init__(self):
        self.waits = []

    def __call__(self, s):
        self.waits.append(s)


def model_for(server, clock=None, **kw):
    kw.setdefault("timeout", 2.0)
    kw.setdefault("max_retries", 3)
    kw.setdefault("backoff", 0.01)
    return create("fake-model", base_url=server.url, sleep=clock or Clock(), **kw)


def episode(task, model, **kw):
    return run_episode(task, planner("cot-sc-sa", model=model, **kw))


def test_a_healthy_server_plays_the_whole_episode(server, task):
    m = model_for(server)
    ep = episode(task, m)
    assert ep.verdict.success and ep.error is None and ep.plan == list(task.answer)
    assert ep.model_calls == len(server.chat_requests) == len(task.answer)
    call = ep.steps[0].trace["calls"][0]
    assert call["prompt_tokens"] == 100 and call["completion_tokens"] == 10 and call["cost_usd"] is None
    body = server.chat_requests[0]["body"]
    assert body["model"] == "fake-model" and body["temperature"] == 0.0 and body["max_tokens"] == 384
    assert [m["role"] for m in body["messages"]] == ["system", "user"]


@pytest.mark.parametrize("fault", ["429", "500", "503", "drop", "close"])
def test_transient_faults_are_retried_and_the_episode_succeeds(server, task, fault):
    clock = Clock()
    m = model_for(server, clock)
    server.push(fault, fault)  # the first call fails twice, then succeeds
    ep = episode(task, m)
    assert ep.verdict.success and ep.error is None, ep.verdict.reasons
    assert server.behaviours[:3] == [fault, fault, "ok"] and len(clock.waits) == 2
    assert clock.waits[1] > clock.waits[0] * 0.9  # exponential (with jitter)


def test_429_retry_after_is_honoured(server):
    clock = Clock()
    m = model_for(server, clock)
    server.push("429:3")
    c = m.complete([Message("user", "Iteration 1:")], GenerationParams(max_tokens=8))
    assert c.retries == 1 and clock.waits == [3.0]


def test_a_slow_server_times_out_and_the_retry_succeeds(server, task):
    m = model_for(server, timeout=0.4)
    server.push("slow:1.5")
    c = m.complete([Message("user", "Iteration 1:")], GenerationParams(max_tokens=8))
    assert c.retries == 1 and c.latency_s >= 0.4 and c.text.startswith("Description")
    server.push(*["slow:1.0"] * 5)  # always too slow: a recorded failure, and the next episode runs
    m = model_for(server, timeout=0.3, max_retries=1)
    ep = episode(task, m)
    assert not ep.verdict.success and "ModelUnavailable" in ep.error and "within 0.3 s" in ep.error
    assert ep.verdict.reasons[0] == ep.error and ep.steps == []
    ep2 = episode(task, model_for(server))
    assert ep2.verdict.success


@pytest.mark.parametrize("garbage", ["garbage", "garbage-json", "garbage-json-ctype"])
def test_a_garbage_body_is_a_recorded_failure_and_the_run_goes_on(server, task, garbage):
    m = model_for(server)
    server.push("ok", "ok", garbage)  # two steps play, the third answer is garbage
    ep = episode(task, m)
    assert not ep.verdict.success and ep.error and "ModelResponseError" in ep.error
    assert "not a chat completion" in ep.error or "without choices" in ep.error
    assert ep.plan == list(task.answer[:2]) and "failed at step 3" in ep.verdict.reasons[0]
    assert ep.error_trace
    ep2 = episode(task, m)  # the same model, the next episode
    assert ep2.verdict.success and ep2.error is None


def test_connection_dropped_every_time_is_a_recorded_failure(server, task):
    m = model_for(server, max_retries=2)
    server.push("ok", *["drop"] * 3)
    ep = episode(task, m)
    assert not ep.verdict.success and "ModelUnavailable" in ep.error and "gave up after 2 retries" in ep.error
    assert ep.plan == list(task.answer[:1])
    assert episode(task, m).verdict.success


def test_an_unreachable_server_is_a_clear_error(task):
    import socket

    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()  # nothing listens there now
    m = create("fake-model", base_url=f"http://127.0.0.1:{port}/v1", max_retries=1, backoff=0.01, timeout=2)
    with pytest.raises(ModelUnavailable, match=f"127.0.0.1:{port}"):
        m.check()
    ep = episode(task, m)
    assert not ep.verdict.success and "ModelUnavailable" in ep.error and f"127.0.0.1:{port}" in ep.error


def test_nothing_already_computed_is_lost(server, task, tmp_path):
    """A run over two tasks, the server dies during the first; the rerun asks only what was not answered."""
    cache = tmp_path / "models.sqlite"
    m = CachedModel(model_for(server, max_retries=1), cache, "readwrite")
    server.push("ok", "ok", "ok", "ok", *["500"] * 2)
    first = episode(task, m)
    assert not first.verdict.success and "HTTP 500" in first.error and len(first.plan) == 4
    second = episode(task, m)  # the run goes on once the server is back
    assert second.verdict.success
    answered = len(server.chat_requests)

    m2 = CachedModel(model_for(server), cache, "readwrite")  # the rerun, a new process
    again = episode(task, m2)
    assert again.verdict.success and m2.calls == 0 and m2.hits == len(task.answer)
    assert len(server.chat_requests) == answered  # the server was not asked again


def test_cache_second_run_makes_no_calls_and_gives_identical_results(server, task, tmp_path):
    cache = tmp_path / "models.sqlite"
    m1 = CachedModel(model_for(server), cache, "readwrite")
    a = episode(task, m1)
    n = len(server.chat_requests)
    m2 = CachedModel(model_for(server), cache, "readwrite")
    b = episode(task, m2)
    assert m1.calls == n and m2.calls == 0 and len(server.chat_requests) == n
    assert a.plan == b.plan and a.verdict == b.verdict and a.tokens == b.tokens
    assert all(c["cached"] for s in b.steps for c in s.trace["calls"])


def test_images_go_as_data_urls_and_are_dropped_for_text_only_models(server):
    png = b"\x89PNG\r\n\x1a\n" + b"\x01" * 40
    m = model_for(server)  # an unknown model name: images are sent
    c = m.complete([Message("system", "S"), Message("user", "look", (png,))], GenerationParams(max_tokens=8))
    parts = server.chat_requests[-1]["body"]["messages"][1]["content"]
    assert c.images_dropped == 0 and parts[0] == {"type": "text", "text": "look"}
    assert parts[1]["type"] == "image_url" and parts[1]["image_url"]["url"].startswith("data:image/png;base64,iVBORw0KGgo")
    t = model_for(server, vision=False, system_role=False)
    c = t.complete([Message("system", "S"), Message("user", "look", (png,))], GenerationParams(max_tokens=8))
    body = server.chat_requests[-1]["body"]
    assert c.images_dropped == 1 and body["messages"] == [{"role": "user", "content": "S\n\nlook"}]


def test_constraints_are_sent_as_the_server_expects(server):
    g = 'root ::= "a" | "b"'
    schema = {"type": "object", "properties": {"skill": {"type": "string"}}, "required": ["skill"]}
    m = model_for(server)
    m.complete([Message("user", "x")], GenerationParams(max_tokens=8, constraint={"grammar": g}))
    assert server.chat_requests[-1]["body"]["grammar"] == g
    c = m.complete([Message("user", "x")], GenerationParams(max_tokens=8, constraint={"json_schema": schema}))
    rf = server.chat_requests[-1]["body"]["response_format"]
    assert rf["type"] == "json_schema" and rf["json_schema"]["schema"] == schema and c.meta["constraint"] == "json_schema"
    model_for(server, json_schema_style="llama.cpp").complete([Message("user", "x")],
                                                              GenerationParams(max_tokens=8, constraint={"json_schema": schema}))
    assert server.chat_requests[-1]["body"]["response_format"] == {"type": "json_object", "schema": schema}
    n = model_for(server, grammar_field=None)
    c = n.complete([Message("user", "x")], GenerationParams(max_tokens=8, constraint={"grammar": g}))
    assert "grammar" not in server.chat_requests[-1]["body"] and c.meta["constraint"].startswith("ignored")


def test_the_api_key_never_leaks(task, tmp_path, caplog, capsys, monkeypatch):
    key = "sk-test-LEAKCHECK0123456789abcdefABCDEF"
    caplog.set_level(logging.DEBUG)
    for name in ("openai", "httpx", "httpcore", "httpx2", "httpcore2", "quarc"):
        logging.getLogger(name).setLevel(logging.DEBUG)
    monkeypatch.setenv("OPENAI_API_KEY", key)
    with FakeOpenAI(reference_answerer(task), require_key=key) as srv:
        m = CachedModel(create("fake-model", base_url=srv.url, backoff=0.01, sleep=Clock()), tmp_path / "c.sqlite",
                        "readwrite")
        srv.push("429", "500")  # retries are logged
        ep = episode(task, m)
        assert ep.verdict.success
        sent = {k.lower(): v for k, v in srv.chat_requests[0]["headers"].items()}
        assert sent["authorization"] == f"Bearer {key}"  # it was used...
        # ...and the server rejects a wrong one, echoing it as OpenAI does
        wrong = "sk-test-WRONGKEY0123456789abcdefABCDEF"
        bad = create("fake-model", base_url=srv.url, api_key=wrong, sleep=Clock())
        with pytest.raises(ModelUnavailable, match="rejected the API key") as e:
            bad.complete([Message("user", "x")])
        assert wrong not in str(e.value)
        srv.push("401")
        ep_bad = episode(task, m.model.__class__("fake-model", base_url=srv.url, sleep=Clock()))
        assert not ep_bad.verdict.success and "API key" in ep_bad.error
        m.store.export_jsonl(tmp_path / "run.jsonl")
    # a key-less request to a server that demands one says so
    with FakeOpenAI(require_key=key) as srv:
        monkeypatch.delenv("OPENAI_API_KEY")
        with pytest.raises(ModelUnavailable, match="requires an API key"):
            create("fake-model", base_url=srv.url).complete([Message("user", "x")])
    out = capsys.readouterr()
    texts = {
        "logs": caplog.text + "\n".join(r.getMessage() for r in caplog.records),
        "stdout/stderr": out.out + out.err,
        "episode": json.dumps(ep.to_dict()) + json.dumps([s.to_dict() for s in ep.steps], default=str),
        "failed episode": json.dumps(ep_bad.to_dict()) + str(ep_bad.error_trace),
        "repr": repr(m) + str(m.model) + repr(bad),
        "config": json.dumps(m.config()) + json.dumps(bad.config()),
        "cache identity": json.dumps(m.cache_identity()),
    }
    assert "retry" in texts["logs"]  # the retries were logged, so the check below means something
    for where, text in texts.items():
        assert key not in text and wrong not in text, where
    for f in tmp_path.iterdir():  # the cache database (and its WAL), the JSONL export
        data = f.read_bytes()
        assert key.encode() not in data and wrong.encode() not in data, f.name


def test_a_bad_model_name_or_path_says_what_to_check(server):
    m = model_for(server)
    server.push("ok")
    assert m.check() == ["fake-model"]
    bad = create("fake-model", base_url=server.url.removesuffix("/v1"), max_retries=0)
    with pytest.raises(ModelResponseError, match="ends in /v1"):
        bad.complete([Message("user", "x")])


def test_a_recorded_run_replays_without_the_server(server, task, tmp_path):
    """Record through the cache, export, and replay the episode with no server at all."""
    from quarc.models.cache import CacheStore

    db = tmp_path / "models.sqlite"
    recorded = episode(task, CachedModel(model_for(server), db, "write"))
    CacheStore(db).export_jsonl(tmp_path / "run.jsonl")
    n = len(server.chat_requests)
    for source in (db, tmp_path / "run.jsonl"):
        replayed = episode(task, create(f"replay:{source}"))
        assert replayed.plan == recorded.plan and replayed.verdict == recorded.verdict
    assert len(server.chat_requests) == n
    from quarc.suites import load_tasks

    other = load_tasks("quarc").get("distance/1")  # never recorded: a clean, recorded failure
    ep = episode(other, create(f"replay:{db}"))
    assert not ep.verdict.success and "not recorded" in ep.error


@pytest.mark.parametrize("detail", ["high", "low", "auto"])
def test_image_detail_is_sent_with_every_image(server, detail):
    png = b"\x89PNG\r\n\x1a\n" + b"\x01" * 40
    model_for(server, image_detail=detail).complete([Message("user", "look", (png, png))], GenerationParams(max_tokens=8))
    parts = server.chat_requests[-1]["body"]["messages"][0]["content"]
    assert [p["image_url"]["detail"] for p in parts if p["type"] == "image_url"] == [detail, detail]
    model_for(server).complete([Message("user", "look", (png,))], GenerationParams(max_tokens=8))
    assert "detail" not in server.chat_requests[-1]["body"]["messages"][0]["content"][1]["image_url"]


def test_a_bad_image_detail_is_refused_before_any_request(server, capsys):
    from quarc.apps.cli import main

    with pytest.raises(Exception, match="did you mean 'high'"):
        model_for(server, image_detail="hgh")
    n = len(server.requests)
    code = main(["models", "check", "--model", "fake-model", "--base-url", server.url, "--model-option", "image_detail=hgh"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and "did you mean 'high'" in err and len(server.requests) == n
