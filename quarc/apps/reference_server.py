"""A loopback OpenAI-compatible server that answers every planner prompt with the task's
reference plan, after a fixed latency: the model of ``quarc bench sweep`` (and a test tool).

It is a real HTTP server (``POST /v1/chat/completions``, ``GET /v1/models``) in a process of its
own, so that a benchmark pays what a client pays: JSON bodies with base64 images, connections,
waiting. The answer comes from :class:`~quarc.apps.bench_loop.ReferenceFollower` (the task is
found by the instruction in the prompt, the answer is in the format the system prompt asks for).

``python -m quarc.apps.reference_server --latency 2 --port 0`` prints ``listening on URL`` and
serves until stopped (SIGTERM, Ctrl-C, or the end of the process that started it).
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
import threading
import time
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

from quarc.apps.bench_loop import ReferenceFollower
from quarc.models.base import Message
from quarc.suites import load_tasks

MODEL_NAME = "reference-follower"


def _text(content) -> str:
    if isinstance(content, str):
        return content
    return "".join(p.get("text", "") for p in content or [] if isinstance(p, dict) and p.get("type") == "text")


class ReferenceServer(ThreadingHTTPServer):
    daemon_threads = True
    request_queue_size = 256

    def __init__(self, host: str, port: int, tasks, latency_s: float):
        self.follower = ReferenceFollower(tasks)
        self.latency_s = float(latency_s)
        self.lock = threading.Lock()
        self.requests = 0
        self.in_flight = self.peak_in_flight = 0  # requests being answered at once (the most of them so far)
        super().__init__((host, port), _Handler)

    @property
    def url(self) -> str:
        host, port = self.server_address[:2]
        return f"http://{host}:{port}/v1"


class _Handler(BaseHTTPRequestHandler):
    protocol_version = "HTTP/1.1"
    disable_nagle_algorithm = True  # headers and body are two writes: no 40 ms delayed-ACK stall between them
    server: ReferenceServer

    def log_message(self, *a):  # quiet
        pass

    def _send(self, status: int, payload: dict) -> None:
        data = json.dumps(payload).encode()
        self.send_response(status)
        self.send_header("Content-Type", "application/json")
        self.send_header("Content-Length", str(len(data)))
        self.end_headers()
        self.wfile.write(data)

    def do_GET(self):  # noqa: N802 - the http.server interface
        if self.path.rstrip("/").endswith("/models"):
            self._send(200, {"object": "list", "data": [{"id": MODEL_NAME, "object": "model", "owned_by": "quarc"}]})
        else:
            self._send(404, {"error": {"message": f"no route {self.path}", "type": "not_found"}})

    def do_POST(self):  # noqa: N802
        t0 = time.monotonic()
        n = int(self.headers.get("Content-Length") or 0)
        try:
            body = json.loads(self.rfile.read(n))
            messages = [Message(m["role"], _text(m.get("content"))) for m in body["messages"]]
            c = self.server.follower.complete(messages)
        except (ValueError, KeyError, TypeError, StopIteration) as e:
            self._send(400, {"error": {"message": f"not a planner prompt of the suite: {type(e).__name__}: {e}",
                                       "type": "invalid_request_error"}})
            return
        srv = self.server
        with srv.lock:
            srv.requests += 1
            srv.in_flight += 1
            srv.peak_in_flight = max(srv.peak_in_flight, srv.in_flight)
        try:
            time.sleep(max(0.0, srv.latency_s - (time.monotonic() - t0)))
        finally:
            with srv.lock:
                srv.in_flight -= 1
        self._send(200, {"id": "chatcmpl-reference", "object": "chat.completion", "created": int(time.time()),
                         "model": MODEL_NAME,
                         "choices": [{"index": 0, "message": {"role": "assistant", "content": c.text},
                                      "finish_reason": "stop"}],
                         "usage": {"prompt_tokens": c.prompt_tokens, "completion_tokens": c.completion_tokens,
                                   "total_tokens": c.prompt_tokens + c.completion_tokens}})


def _end_with_parent(srv: ReferenceServer, parent: int) -> None:
    """A benchmark that dies (killed, crashed) does not leave its server behind."""
    while os.getppid() == parent:
        time.sleep(1.0)
    srv.shutdown()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m quarc.apps.reference_server", description=__doc__.split("\n\n")[0])
    ap.add_argument("--host", default="127.0.0.1")
    ap.add_argument("--port", type=int, default=0, help="0: any free port")
    ap.add_argument("--latency", type=float, default=2.0, help="seconds from request to answer (default 2)")
    ap.add_argument("--tasks", default="quarc", help="the suite whose references are answered")
    a = ap.parse_args(argv)
    srv = ReferenceServer(a.host, a.port, load_tasks(a.tasks).tasks, a.latency)
    signal.signal(signal.SIGTERM, lambda *_: threading.Thread(target=srv.shutdown, daemon=True).start())
    threading.Thread(target=_end_with_parent, args=(srv, os.getppid()), daemon=True).start()
    print(f"listening on {srv.url}", flush=True)
    try:
        srv.serve_forever(poll_interval=0.2)
    except KeyboardInterrupt:
        pass
    finally:
        srv.server_close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
