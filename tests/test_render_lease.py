"""A world holds no GL context between frames (quarc.sim.render): each frame takes an idle context
of its model's signature and gives it back. Its pixels and segmentations are those of a world
that keeps a context of its own, as every world did before."""

from __future__ import annotations

import threading

import numpy as np
import pytest

pytest.importorskip("mujoco")

#: (suite, task id, world size or None for the default (buffers of 1920x1080), skills executed, scale the meshes)
WORLDS = (
    ("quarc", "general_easy/1", None, 2, False),
    ("quarc", "obstacles/1", None, 3, False),
    ("quarc-plus", "spatial_relationship/11", None, 2, False),
    ("quarc-plus", "distance/1", (2560, 1440), 2, False),  # a larger offscreen buffer: another signature
    ("quarc", "amount_ambiguity/1", None, 2, True),  # other meshes (scaled): another signature
)


def _ops(index: int, skills: int, scaled: bool) -> list[tuple]:
    """What is done to one world, in its order: skills executed between images and segmentations."""
    ops = [("exec", 0)]
    if scaled:  # its meshes change before its first frame (a context uploads them)
        ops += [("exec", i) for i in range(1, skills)] + [("scale",)]
    ops += [("render", 480, 270), ("segment", 320, 180), ("food", 480, 270)]
    if not scaled:
        ops += [("exec", i) for i in range(1, skills)]
    ops += [("render", 640, 360), ("render", 480, 270), ("segment", 480, 270)]
    return [(index, *op) for op in ops]


def _do(world, task, op):
    import mujoco

    from quarc.planners.base import encode_png

    kind, args = op[0], op[1:]
    if kind == "exec":
        world.execute(task.answer[args[0]])
        return None
    if kind == "scale":
        world.sim.m.mesh_vert[:] *= 1.02
        return None
    if kind == "render":
        rgb = world.render(*args)
        return rgb, encode_png(rgb)
    if kind == "segment":  # as visible_food does: the kinematics, then the renderer's segmentation
        mujoco.mj_kinematics(world.sim.m, world.sim.d)
        return world.renderer.segment(world.sim.d, *args)
    return world.visible_food(*args)


def _build(tasks):
    from quarc.robot.world import MujocoWorld

    worlds = []
    for (_, _, size, _, _), t in zip(WORLDS, tasks):
        worlds.append(MujocoWorld(t, "fast", *(size or ())))
    return worlds


def _same(a, b) -> bool:
    if a is None or b is None:
        return a is b
    if isinstance(a, dict):
        return a == b
    rgb_or_seg, other = a
    if isinstance(other, bytes):  # an image: its pixels and its PNG's bytes
        return np.array_equal(rgb_or_seg, b[0]) and other == b[1]
    return np.array_equal(rgb_or_seg, b[0]) and np.array_equal(other, b[1])


@pytest.fixture(scope="module")
def tasks():
    from quarc.suites import load_tasks

    suites = {s: load_tasks(s) for s in {w[0] for w in WORLDS}}
    return [suites[s].get(tid) for s, tid, *_ in WORLDS]


def test_interleaved_frames_of_many_worlds_in_two_threads_are_those_of_worlds_with_their_own_context(
        tasks, monkeypatch):
    from quarc.sim import render

    per_world = [_ops(i, w[3], w[4]) for i, w in enumerate(WORLDS)]
    assert all(len(t.answer) >= w[3] for t, w in zip(tasks, WORLDS))

    # the reference: each world on its own, with a context of its own for its life (one that
    # cannot be released stays its renderer's, as every context did before)
    render.free_pool()
    with monkeypatch.context() as mp:
        mp.setattr(render, "_released", lambda ctx: False)
        worlds = _build(tasks)
        reference = {}
        for ops in per_world:
            for k, op in enumerate(ops):
                reference[op[0], k] = _do(worlds[op[0]], tasks[op[0]], op[1:])
        contexts = [w.renderer.last_context for w in worlds]
        assert all(w.renderer.holds_context for w in worlds)
        for w in worlds:
            w.close()
    assert len({id(c) for c in contexts}) == len(WORLDS) and render.pooled() == []

    # the same, every world's next operation in turn (round robin), the turns alternating
    # between two threads, each frame on a context taken for it
    schedule = []
    for k in range(max(len(ops) for ops in per_world)):
        schedule += [(op[0], k, op) for ops in per_world if k < len(ops) for op in [ops[k]]]
    worlds = _build(tasks)
    results, errors, turn, cond = {}, [], [0], threading.Condition()

    def thread(parity: int) -> None:
        for n in range(parity, len(schedule), 2):
            with cond:
                if not cond.wait_for(lambda: turn[0] == n, timeout=120):
                    errors.append(f"turn {n} never came")
                    return
            i, k, op = schedule[n]
            try:
                results[i, k] = _do(worlds[i], tasks[i], op[1:])
                assert not worlds[i].renderer or not worlds[i].renderer.holds_context
            except Exception as e:  # reported below
                errors.append(e)
            with cond:
                turn[0] += 1
                cond.notify_all()

    threads = [threading.Thread(target=thread, args=(p,)) for p in (0, 1)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    assert not errors, errors
    idle = render.pooled()
    for w in worlds:
        w.close()
    assert results.keys() == reference.keys()
    differ = [key for key in reference if not _same(results[key], reference[key])]
    assert not differ, [(key, per_world[key[0]][key[1]]) for key in differ]
    renders = [key for key in reference if per_world[key[0]][key[1]][1] in ("render", "segment", "food")]
    assert len(renders) == 6 * len(WORLDS)
    # three signatures (the scenes' meshes, the scaled meshes, the larger buffer): three idle
    # contexts, whatever the number of worlds
    assert len(idle) == 3 and len({sig for sig, _ in idle}) == 3
    render.free_pool()
