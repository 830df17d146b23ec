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
