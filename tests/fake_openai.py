"""A small OpenAI-compatible server on 127.0.0.1 that misbehaves on purpose (for fault tests).

Each request to ``/v1/chat/completions`` takes the next behaviour from ``script`` (``ok`` once
the script is empty):

``ok``            a well-formed completion whose text is ``answer(body)``
``slow:S``        sleep S seconds, then ``ok`` (the client has usually timed out by then)
``429`` / ``429:S``  HTTP 429, with ``Retry-After: S`` when given
``500`` / ``503`` an HTTP error with a JSON error body
``401``           HTTP 401 whose message echoes the bearer token, as OpenAI does
``garbage``       HTTP 200 with a body that is not JSON
``garbage-json``  HTTP 200 with JSON that is not a completion
``drop``          HTTP 200 headers and half the body, then the connection is closed
``close``         the connection is closed before any answer
``gate``          wait until ``gate`` is set (at most :data:`TRICKLE_CAP_S` s), then ``ok``
``trickle:S``     a well-formed completion (status line, headers and body) sent one byte every
                  S seconds: each read is quick, the whole answer takes minutes
``trickle-body:S`` the headers at once, then the body one byte every S seconds
``trickle-forever:S`` the headers at once, then a body that never ends, one byte every S seconds

``default`` is the behaviour once the script is empty (``ok``); ``models_behaviour`` is that of
``GET /models`` (``ok``, or one of the trickles). Paths are matched without their query string.

Every request is recorded (path, headers, body). Threads are daemons and every wait is bounded
(a trickle stops after :data:`TRICKLE_CAP_S` seconds, or when the client hangs up).
"""

from __future__ import annotations

import json
import re
import socket
import threading
import time
from collections.abc import Callable
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from urllib.parse import urlsplit

#: A trickle ends after this many seconds whatever the client does (so that a test that fails
#: fails in bounded time: a client that honours a deadline of a few seconds never sees the end).
TRICKLE_CAP_S = 30.0


def completion_body(text: str, model: str = "fake-model", prompt_tokens: int = 100, completion_tokens: int = 10) -> dict:
    return {"id": "chatcmpl-fake", "object": "chat.completion", "created": int(time.time()), "model": model,
            "choices": [{"index": 0, "message": {"role": "assistant", "content": text}, "finish_reason": "stop"}],
            "usage": {"prompt_tokens": prompt_tokens, "completion_tokens": completion_tokens,
                      "total_tokens": prompt_tokens + completion_tokens}}


class FakeOpenAI:
    def __init__(self, answer: Callable[[dict], str] = lambda body: "OK", require_key: str | None = None,
                 model: str = "fake-model", default: str = "ok", models_behaviour: str = "ok"):
        self.answer = answer
        self.default = default
        self.models_behaviour = models_behaviour
        self.gate = threading.Event()
        self.require_key = require_key
        self.model = model
        self.script: list[str] = []
        self.requests: list[dict] = []
        self.behaviours: list[str] = []
        self.lock = threading.Lock()
        self.server: ThreadingHTTPServer | None = None

    # --- control ---------------------------------------------------------------------------
    def push(self, *behaviours: str) -> None:
        with self.lock:
            self.script.extend(behaviours)

    def clear(self) -> None:
        with self.lock:
            self.script.clear()

    @property
    def chat_requests(self) -> list[dict]:
        return [r for r in self.requests if urlsplit(r["path"]).path.endswith("/chat/completions")]

    @property
    def url(self) -> str:
        host, port = self.server.server_address[:2]
        return f"http://{host}:{port}/v1"

    def __enter__(self):
        fake = self

        class Handler(BaseHTTPRequestHandler):
            protocol_version = "HTTP/1.1"

            def log_message(self, *a):  # quiet
                pass

            def _send(self, status: int, payload: bytes, headers: dict | None = None, ctype="application/json"):
                self.send_response(status)
                self.send_header("Content-Type", ctype)
                self.send_header("Content-Length", str(len(payload)))
                for k, v in (headers or {}).items():
                    self.send_header(k, v)
                self.end_headers()
                self.wfile.write(payload)

            def _authorised(self) -> bool:
                if fake.require_key is None:
                    return True
                auth = self.headers.get("Authorization", "")
                if auth == f"Bearer {fake.require_key}":
                    return True
                token = auth.removeprefix("Bearer ")
                msg = {"error": {"message": f"Incorrect API key provided: {token}. You can find your API key at "
                                            "https://example.invalid/keys.", "type": "invalid_request_error",
                                 "code": "invalid_api_key"}}
                self._send(401, json.dumps(msg).encode())
                return False

            def _trickle(self, kind: str, arg: str, payload: bytes):
                """Send ``payload`` as a 200 answer one byte every ``arg`` s (see the module doc)."""
                delay = float(arg or 0.5)
                head = (f"HTTP/1.1 200 OK\r\nContent-Type: application/json\r\n"
                        f"Content-Length: {len(payload) if kind != 'trickle-forever' else 10**9}\r\n\r\n").encode()
                end = time.monotonic() + TRICKLE_CAP_S
                if kind != "trickle":
                    self.wfile.write(head)
                    self.wfile.flush()
                    head = b""
                data = head + payload if kind != "trickle-forever" else b" " * 10**6
                self.close_connection = True
                for i in range(len(data)):
                    if time.monotonic() > end:
                        break
                    self.wfile.write(data[i:i + 1])
                    self.wfile.flush()
                    time.sleep(delay)

            def do_GET(self):
                fake.requests.append({"path": self.path, "headers": dict(self.headers), "body": None})
                if not self._authorised():
                    return
                if urlsplit(self.path).path.rstrip("/").endswith("/models"):
                    payload = json.dumps({"object": "list", "data": [
                        {"id": fake.model, "object": "model", "created": 0, "owned_by": "fake"}]}).encode()
                    kind, _, arg = fake.models_behaviour.partition(":")
                    if kind.startswith("trickle"):
                        try:
                            return self._trickle(kind, arg, payload)
                        except OSError:
                            return  # the client gave up
                    self._send(200, payload)
                else:
                    self._send(404, b'{"error": {"message": "not found"}}')

            def do_POST(self):
                n = int(self.headers.get("Content-Length", "0"))
                raw = self.rfile.read(n)
                try:
                    body = json.loads(raw)
                except ValueError:
                    body = None
                if not urlsplit(self.path).path.endswith("/v1/chat/completions"):
                    fake.requests.append({"path": self.path, "headers": dict(self.headers), "body": body})
                    return self._send(404, b'{"error": {"message": "Not Found"}}')
                with fake.lock:
                    behaviour = fake.script.pop(0) if fake.script else fake.default
                    fake.requests.append({"path": self.path, "headers": dict(self.headers), "body": body,
                                          "t": time.monotonic()})
                    fake.behaviours.append(behaviour)
                try:
                    self._behave(behaviour, body)
                except (BrokenPipeError, ConnectionResetError, OSError):
                    pass  # the client gave up (a timeout): nothing to do

            def _behave(self, behaviour: str, body):
                kind, _, arg = behaviour.partition(":")
                if kind == "401":
                    msg = {"error": {"message": f"Incorrect API key provided: "
                                                f"{self.headers.get('Authorization', '').removeprefix('Bearer ')}",
                                     "code": "invalid_api_key"}}
                    return self._send(401, json.dumps(msg).encode())
                if not self._authorised():
                    return
                if kind == "gate":
                    fake.gate.wait(TRICKLE_CAP_S)
                    kind = "ok"
                if kind == "slow":
                    time.sleep(min(float(arg or 1.0), 10.0))
                    kind = "ok"
                if kind == "ok":
                    text = fake.answer(body)
                    return self._send(200, json.dumps(completion_body(text, fake.model)).encode())
                if kind == "429":
                    return self._send(429, b'{"error": {"message": "Rate limit reached", "type": "rate_limit"}}',
                                      {"Retry-After": arg} if arg else None)
                if kind in ("500", "502", "503"):
                    return self._send(int(kind), b'{"error": {"message": "the server had an error"}}')
                if kind.startswith("trickle"):
                    return self._trickle(kind, arg, json.dumps(completion_body(fake.answer(body), fake.model)).encode())
                if kind == "garbage":
                    return self._send(200, b"<html>502 Bad Gateway... or something else entirely", ctype="text/html")
                if kind == "garbage-json-ctype":
                    return self._send(200, b"{this is not json", ctype="application/json")
                if kind == "garbage-json":
                    return self._send(200, b'{"hello": "world"}')
                if kind == "drop":
                    payload = json.dumps(completion_body(fake.answer(body), fake.model)).encode()
                    self.send_response(200)
                    self.send_header("Content-Type", "application/json")
                    self.send_header("Content-Length", str(len(payload)))
                    self.end_headers()
                    self.wfile.write(payload[: len(payload) // 2])
                    self.wfile.flush()
                    self.close_connection = True
                    self.connection.shutdown(socket.SHUT_RDWR)
                    return
                if kind == "close":
                    self.close_connection = True
                    self.connection.shutdown(socket.SHUT_RDWR)
                    return
                raise ValueError(f"unknown behaviour {behaviour!r}")

        self.server = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.server.daemon_threads = True
        self.thread = threading.Thread(target=self.server.serve_forever, kwargs={"poll_interval": 0.05}, daemon=True)
        self.thread.start()
        return self

    def __exit__(self, *exc):
        self.server.shutdown()
        self.server.server_close()
        self.thread.join(timeout=5)


# --- answers that follow a task's reference plan --------------------------------------------
def user_text(body: dict) -> str:
    for m in reversed(body.get("messages", [])):
        if m["role"] == "user":
            c = m["content"]
            return c if isinstance(c, str) else " ".join(p.get("text", "") for p in c if p.get("type") == "text")
    return ""


def reference_answerer(task) -> Callable[[dict], str]:
    """Answers every planner prompt with the rest of ``task``'s reference plan, in the sequence format."""
    from quarc.planners.parsing import lettered
    from quarc.tasks.skills import skill_set

    skills = skill_set(task.colors)
    letters = dict(zip(skills, lettered(skills)))

    def answer(body: dict) -> str:
        text = user_text(body)
        its = re.findall(r"Iteration (\d+):", text)
        step = int(its[-1]) if its else 1
        rest = list(task.answer[step - 1:]) or ["DONE"]
        lines = ["Description: follow the order, one scoop at a time."]
        for k, s in enumerate(rest, step):
            lines += [f"Iteration {k}:", f"    Output: {letters[s]}"]
        return "\n".join(lines)

    return answer
