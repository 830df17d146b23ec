"""Serving the app: loopback unless told otherwise, on a socket bound before anything runs.

``uvicorn`` runs the app either in the foreground (``quarc serve``) or in a thread beside a run
(``quarc eval --serve``, ``quarc play``), on a socket this module binds first, so that a port in
use or a refused address is one clear error before any episode starts, and ``--port 0`` takes a
free port whose URL is then printed.
"""

from __future__ import annotations

import ipaddress
import socket
import threading

from quarc.errors import QuarcError


def is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False


def check_bind(host: str, allow_remote: bool) -> None:
    """Refuse a non-loopback address unless ``allow_remote`` (``--allow-remote``) says so."""
    if not is_loopback(host) and not allow_remote:
        raise QuarcError(f"refusing to serve on {host}: it is not a loopback address, and runs would be readable "
                         "from the network; pass --allow-remote as well to do that")


def bind(host: str, port: int) -> socket.socket:
    """A listening socket on (host, port); port 0 takes a free one."""
    try:
        infos = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)
    except socket.gaierror as e:
        raise QuarcError(f"cannot serve on {host}: {e.strerror}") from e
    family, _, _, _, addr = infos[0]
    sock = socket.socket(family, socket.SOCK_STREAM)
    try:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        sock.bind(addr)
        sock.listen(64)
    except OSError as e:
        sock.close()
        raise QuarcError(f"cannot listen on {host}:{port}: {e.strerror}") from e
    sock.set_inheritable(True)
    return sock


def url_of(sock: socket.socket, path: str = "/") -> str:
    host, port = sock.getsockname()[:2]
    shown = f"[{host}]" if ":" in host else host
    return f"http://{shown}:{port}{path}"


class Server:
    """uvicorn serving ``app`` on ``sock``; :meth:`start` runs it in a thread, :meth:`run` here."""

    def __init__(self, app, sock: socket.socket):
        import uvicorn  # the web stack is an extra: imported only to serve

        self.sock = sock
        self._server = uvicorn.Server(uvicorn.Config(app, log_level="warning", access_log=False, lifespan="off",
                                                     timeout_graceful_shutdown=2))
        self._thread: threading.Thread | None = None

    def run(self) -> None:
        self._server.run(sockets=[self.sock])

    def start(self) -> "Server":
        self._thread = threading.Thread(target=self.run, name="quarc-web", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._server.should_exit = True
        if self._thread is not None:
            self._thread.join(timeout=10)
        self.sock.close()
