"""A closed MuJoCo world is freed at once by reference counting, without the garbage collector:
its parts hold no reference cycle (a pool of worlds, quarc.eval.pool, builds and drops worlds
while episodes run, and a full collection of a sweep's heap costs tens of ms each time)."""

import gc
import weakref

import pytest

pytest.importorskip("mujoco")

from quarc.robot.world import MujocoWorld  # noqa: E402


@pytest.mark.parametrize("physics", ["fast", "full"])
def test_a_closed_world_leaves_no_reference_cycle(builtin, physics):
    task = next(t for t in builtin.tasks if len(t.answer) >= 3)
    # the process's first frame imports parts of PyOpenGL, which keeps the traceback of an import
    # it tried (and with it the calling frames, and the world in them): not this world's doing
    MujocoWorld(task, physics=physics, width=96, height=54).render(48, 27)
    gc.collect()
    gc.disable()
    try:
        w = MujocoWorld(task, physics=physics, width=96, height=54)
        w.render(48, 27)
        saved = w.save_state()
        for skill in task.answer[:2]:
            w.execute(skill)
        w.check(task.answer[2])
        w.restore_state(saved)
        del saved  # what was restored holds nothing of the saved copy (its balls follow this simulation)
        assert w.sim.balls.sim is w.sim
        w.execute(task.answer[0])
        w.visible_food(48, 27)
        parts = [weakref.ref(x) for x in (w, w.sim, w.sim.balls, w.events, w.scene, w.toolkit)]
        w.close()
        del w
        alive = [type(r()).__name__ for r in parts if r() is not None]
        assert not alive, f"held by a reference cycle: {alive}"
    finally:
        gc.enable()
