"""A Ray cluster of several nodes on 127.0.0.1, started as a user starts one on several machines
(``ray start --head``, then ``ray start --address`` per node, each with its own resources, temp
dir and ports), and torn down by the process ids of its own nodes only (``ray stop`` would end
every Ray cluster of the machine, other people's included)."""

from __future__ import annotations

import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

RAY = str(Path(sys.executable).with_name("ray"))


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Node:
    def __init__(self, name: str, temp: Path):
        self.name, self.temp = name, temp

    def pids(self) -> list[int]:
        """Every process of this node (its temp dir is in their command lines or open files)."""
        out = []
        key = str(self.temp).encode()
        for d in Path("/proc").iterdir():
            if not d.name.isdigit() or int(d.name) == os.getpid():
                continue
            try:
                if key in (d / "cmdline").read_bytes():
                    out.append(int(d.name))
            except OSError:
                pass
        return out

    def kill(self) -> int:
        """SIGKILL to the node's processes, as when its machine goes away; how many were killed."""
        pids = self.pids()
        for p in pids:
            try:
                os.kill(p, signal.SIGKILL)
            except ProcessLookupError:
                pass
        return len(pids)


class LoopbackCluster:
    def __init__(self, nodes: int = 2, cpus_per_node: int = 1, env: dict | None = None):
        self.n, self.cpus = nodes, cpus_per_node
        # token authentication with a token of the cluster's own (in the environment of its nodes
        # and of the drivers given self.env), not whatever ~/.ray holds
        self.env = {**os.environ, "RAY_USAGE_STATS_ENABLED": "0", "RAY_AUTH_MODE": "token",
                    "RAY_AUTH_TOKEN": secrets.token_hex(16), **(env or {})}
        self.nodes: list[Node] = []
        self.address = ""

    def _start(self, args: list[str], temp: Path) -> None:
        ports = ["--node-manager-port", str(free_port()), "--object-manager-port", str(free_port()),
                 "--dashboard-agent-listen-port", str(free_port()), "--dashboard-agent-grpc-port", str(free_port()),
                 "--runtime-env-agent-port", str(free_port()), "--metrics-export-port", str(free_port()),
                 "--min-worker-port", "0", "--max-worker-port", "0"]
        r = subprocess.run([RAY, "start", *args, "--node-ip-address", "127.0.0.1", "--num-cpus", str(self.cpus),
                            "--temp-dir", str(temp), "--disable-usage-stats", *ports], env=self.env,
                           capture_output=True, text=True, timeout=180)
        if r.returncode != 0:
            raise RuntimeError(f"ray start {' '.join(args)} failed: {r.stderr[-2000:]}")

    def __enter__(self):
        try:
            for i in range(self.n):
                temp = Path(tempfile.mkdtemp(prefix=f"qr{i}-", dir="/tmp"))  # short: Ray's socket paths
                node = Node(f"node{i}", temp)
                self.nodes.append(node)
                if i == 0:
                    port = free_port()
                    self.address = f"127.0.0.1:{port}"
                    self._start(["--head", "--port", str(port), "--include-dashboard", "false",
                                 "--resources", '{"head": 1}'], temp)
                else:
                    self._start(["--address", self.address, "--resources", f'{{"node{i}": 1}}'], temp)
            self.wait_for_nodes(self.n)
        except BaseException:
            self.__exit__()
            raise
        return self

    def alive_nodes(self) -> int:
        code = ("import ray, sys; ray.init(address=sys.argv[1], log_to_driver=False); "
                "print(sum(1 for n in ray.nodes() if n['Alive']))")
        r = subprocess.run([sys.executable, "-c", code, self.address], env=self.env, capture_output=True, text=True,
                           timeout=120)
        return int(r.stdout.strip().splitlines()[-1]) if r.returncode == 0 and r.stdout.strip() else -1

    def wait_for_nodes(self, n: int, timeout: float = 120) -> None:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if self.alive_nodes() == n:
                return
            time.sleep(1)
        raise RuntimeError(f"the cluster at {self.address} did not reach {n} live nodes")

    def __exit__(self, *exc):
        for node in reversed(self.nodes):  # workers first, then the head; never `ray stop`
            node.kill()
        time.sleep(0.5)
        for node in reversed(self.nodes):
            node.kill()
            shutil.rmtree(node.temp, ignore_errors=True)


def speedup(argv=None) -> dict:
    """``python tests/ray_cluster.py [EVAL ARGS]``: the same eval on a one-node and a two-node
    loopback cluster (one CPU per node), wall time of each (docs/PERFORMANCE.md)."""
    import argparse
    import json

    ap = argparse.ArgumentParser()
    ap.add_argument("--limit", default="2")
    ap.add_argument("--image-size", default="960x540")
    a = ap.parse_args(argv)
    quarc = str(Path(sys.executable).with_name("quarc"))
    res = {}
    for n in (1, 2):
        with LoopbackCluster(n, env={"MUJOCO_GL": "egl"}) as c, tempfile.TemporaryDirectory() as tmp:
            cmd = [quarc, "eval", "--planner", "oracle", "--sim", "mujoco", "--limit", a.limit, "--image-size",
                   a.image_size, "--backend", "ray", "--ray-address", c.address, "--workers", str(n), "--quiet",
                   "--out", f"{tmp}/run"]
            t0 = time.perf_counter()
            r = subprocess.run(cmd, env=c.env, capture_output=True, text=True, timeout=3600)
            res[f"{n}_nodes_s"] = round(time.perf_counter() - t0, 1)
            if r.returncode != 0:
                raise RuntimeError(r.stderr[-2000:])
    res["speedup"] = round(res["1_nodes_s"] / res["2_nodes_s"], 2)
    res["load_average"] = [round(x, 2) for x in os.getloadavg()]
    print(json.dumps(res))
    return res


if __name__ == "__main__":
    speedup()
