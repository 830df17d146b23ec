"""The demo: its plumbing with a zero-latency model, and (slow) the real thing on the embedded model."""

import subprocess
import sys

import pytest

from quarc.apps.bench_loop import ReferenceFollower
from quarc.apps.demo import run_demo
from quarc.models import registry
from quarc.suites import load_tasks


def test_demo_plumbing(tmp_path, capsys):
    registry.register("reference-follower", lambda arg=None, **kw: ReferenceFollower(load_tasks("quarc").tasks))
    try:
        assert run_demo(tmp_path, model="reference-follower", sim="symbolic", workers=1) == 0
    finally:
        registry.BACKENDS.unregister("reference-follower")
    out = capsys.readouterr().out
    assert "| Average | 100.0 (5/5) | 100.0 (5/5) |" in out  # both planners follow the reference
    assert "| Average | 100.0 (150/150) |" in out  # the oracle on the whole suite
    assert str(tmp_path / "model" / "report.html") in out and (tmp_path / "oracle" / "report.html").is_file()


@pytest.mark.slow
def test_real_demo_on_the_embedded_model(tmp_path):
    p = subprocess.run([sys.executable, "-m", "quarc", "demo", "--out", str(tmp_path)], capture_output=True,
                       text=True, timeout=1500)
    assert p.returncode == 0, p.stderr[-3000:]
    assert "Closed loop on the embedded model" in p.stdout and "| Average |" in p.stdout
    assert "| Average | 100.0 (150/150) |" in p.stdout
    assert (tmp_path / "model" / "report.html").is_file()
    rows = (tmp_path / "model" / "results.jsonl").read_text().splitlines()
    assert len(rows) == 10
