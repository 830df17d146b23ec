"""The compositional tier in MuJoCo: every reference of ``quarc-plus`` succeeds in fast physics
(slow: about 10 minutes on 2 idle cores; ``quarc replay --tasks quarc-plus --sim mujoco`` is the
same check from the command line), and the typical mistake of a far source fails physically."""

import pytest

pytest.importorskip("mujoco")

from sim_helpers import run, without_pull  # noqa: E402

from quarc.tasks import load_tasks  # noqa: E402


@pytest.fixture(scope="module")
def plus():
    return load_tasks("quarc-plus")


@pytest.mark.slow
def test_every_plus_reference_succeeds_fast(plus):
    bad = [(t.id, r["reasons"]) for t in plus.tasks for r in [run(t, t.answer, "fast")] if not r["success"]]
    assert bad == []


@pytest.mark.slow
def test_a_far_source_scooped_without_pulling_fails_in_mujoco(plus):
    t = next(t for t in plus.tasks if t.constraints == ("reach", "multi"))
    assert run(t, t.answer, "fast")["success"]
    assert not run(t, without_pull(t.answer), "fast")["success"]
