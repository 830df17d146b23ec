from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
V1 = ROOT.parent / "shared" / "quarc-v1"


@pytest.fixture(scope="session")
def v1_path() -> Path:
    if not V1.is_dir():
        pytest.skip(f"the QuARC v1 reference data is not at {V1}")
    return V1


@pytest.fixture(scope="session")
def v1(v1_path):
    from quarc.suites import load_tasks

    return load_tasks(v1_path)


@pytest.fixture(scope="session")
def builtin():
    from quarc.suites import load_tasks

    return load_tasks("quarc")


@pytest.fixture(scope="module")
def reference_server(builtin):
    """The package's reference server on 127.0.0.1 (every prompt answered with the task's
    reference plan after 10 ms), serving in a thread for the module's tests."""
    import threading

    from quarc.apps.reference_server import ReferenceServer  # (only where a test asks for the server)

    srv = ReferenceServer("127.0.0.1", 0, builtin.tasks, latency_s=0.01)
    t = threading.Thread(target=srv.serve_forever, kwargs={"poll_interval": 0.05}, daemon=True)
    t.start()
    yield srv
    srv.shutdown()
    srv.server_close()
