"""A real two-node Ray cluster on 127.0.0.1 (``ray start --head`` and ``ray start --address``, as on
two machines): an eval on it with ``--backend ray --ray-address``, several episodes in flight per
node (``--concurrency 3`` against a loopback model server), one node killed in the middle, and
every episode exactly once at the end (the driver reruns the lost node's episodes on the other,
or ``--resume`` does). The cluster is always torn down, by its own processes' ids."""

import json
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

pytest.importorskip("ray")

from ray_cluster import LoopbackCluster  # noqa: E402
from quarc.apps.reference_server import MODEL_NAME, ReferenceServer  # noqa: E402
from quarc.eval.results import EpisodeKey, read_results  # noqa: E402
from quarc.suites import load_tasks  # noqa: E402

QUARC = str(Path(sys.executable).with_name("quarc"))
pytestmark = pytest.mark.slow


def _rows(out: Path) -> list[dict]:
    p = out / "results.jsonl"
    return list(read_results(p)) if p.exists() else []


def test_an_eval_survives_the_loss_of_a_node(tmp_path):
    out = tmp_path / "run"
    srv = ReferenceServer("127.0.0.1", 0, load_tasks("quarc").tasks, latency_s=0.5)
    threading.Thread(target=srv.serve_forever, kwargs={"poll_interval": 0.05}, daemon=True).start()
    with LoopbackCluster(2, env={"MUJOCO_GL": "egl"}) as cluster:
        cmd = [QUARC, "eval", "--planner", "cot-sc-sa", "--model", MODEL_NAME, "--base-url", srv.url,
               "--max-retries", "0", "--cache", "off", "--sim", "mujoco", "--physics", "fast", "--image-size", "none",
               "--limit", "2", "--backend", "ray", "--ray-address", cluster.address, "--workers", "2",
               "--concurrency", "3", "--quiet", "--out", str(out)]
        run = subprocess.Popen(cmd, env=cluster.env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        try:
            end = time.monotonic() + 600
            while len(_rows(out)) < 2 and run.poll() is None and time.monotonic() < end:
                time.sleep(0.2)
            before = len(_rows(out))
            assert run.poll() is None and before < 10, f"the run ended before a node could be lost ({before} rows)"
            peak = srv.peak_in_flight  # more requests at once than nodes: several episodes in flight on a node
            assert cluster.nodes[1].kill() > 0  # the second machine goes away, its episodes with it
            stdout, stderr = run.communicate(timeout=900)
        finally:
            if run.poll() is None:
                run.kill()
                run.wait()
        print(f"rows before the loss: {before}; the run ended with {run.returncode}")
        if run.returncode != 0:  # Ray could not rerun them: the run says so, and --resume finishes it
            assert "--resume" in stderr, stderr[-2000:]
            r = subprocess.run(cmd + ["--resume"], env=cluster.env, capture_output=True, text=True, timeout=900)
            assert r.returncode == 0, r.stderr[-2000:]
        rows = _rows(out)
    keys = [EpisodeKey.of(r) for r in rows]
    assert len(keys) == 10 and len(set(keys)) == 10, keys  # every episode, once
    assert all(r["success"] and not r.get("error") for r in rows), [r["reasons"] for r in rows if not r["success"]]
    assert before >= 2
    assert peak >= 3, peak
    srv.shutdown()
    srv.server_close()
    summary = json.loads((out / "summary.json").read_text())
    assert summary["planners"]["cot-sc-sa"]["episodes"] == 10
    assert not any(n.pids() for n in cluster.nodes)  # nothing of the cluster is left running
    assert not os.path.exists(cluster.nodes[0].temp)
