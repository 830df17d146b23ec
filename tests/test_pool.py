"""A pool of worlds shared by the episodes in flight (quarc.eval.pool): an episode saved between
two steps and restored into a world that served others in between goes on exactly as in a world
of its own: the same rows, steps, outcomes, faults struck, states and image bytes."""

import hashlib
import json

import pytest

from row_helpers import untimed

from quarc.eval import pool as world_pool
from quarc.eval.episode import EpisodeLoop
from quarc.eval.pool import PooledWorld, WorldPool, world_for
from quarc.planners.scripted import ReferencePlanner
from quarc.world.faults import FaultPlan
from quarc.world.worlds import create_for_run

#: What says how long something took, not what happened.
FAULTS = {"scoop-empty": 0.4, "drop-miss": 0.4, "grasp-slip": 0.3}



def _episodes(builtin, ids_seeds, faults):
    tasks = {t.id: t for t in builtin.tasks}
    return [(tasks[i], s, FaultPlan(dict(faults), s, i) if faults else None) for i, s in ids_seeds]


def _run(episodes, world, image_size):
    """The episodes played a step each in turn (a step of one, then of the next, ...), each with
    the world ``world(task)``; per episode, a hash of its record, steps, faults struck, final
    state and image bytes, and those."""
    loops = []
    for task, _seed, faults in episodes:
        images: dict = {}

        def sink(step, png, images=images):
            images[step] = png
            return f"step_{step:02d}.png"

        w = world(task)
        loops.append((EpisodeLoop(task, w, image_size=image_size, image_sink=sink, faults=faults),
                      ReferencePlanner(), images, w))
    for loop, planner, _, _ in loops:
        planner.reset(loop.task)
    while any(not loop.over for loop, *_ in loops):
        for loop, planner, _, _ in loops:
            if not loop.over:
                d = planner.act(loop.observe())
                loop.record(d.skill, d.trace)
    out = []
    for loop, _, images, w in loops:
        ep = loop.finish("reference")
        record = untimed({"episode": ep.to_dict(), "steps": [s.to_dict() for s in ep.steps],
                           "injected": ep.injected, "final": ep.final_image, "state": repr(loop.world.state)})
        w.close()
        digest = hashlib.sha256(json.dumps(record, sort_keys=True, default=str).encode())
        for k in sorted(images):
            digest.update(images[k])
        out.append((digest.hexdigest(), record, images))
    return out


def _compare(builtin, kind, physics, ids_seeds, faults, image_size, size):
    eps = _episodes(builtin, ids_seeds, faults)
    settings = {"physics": physics}
    alone = _run(eps, lambda t: create_for_run(kind, t, settings), image_size)
    pool = WorldPool(size)
    try:
        pooled = _run(_episodes(builtin, ids_seeds, faults), lambda t: pool.world(kind, t, settings), image_size)
        stats = dict(pool.stats)
    finally:
        pool.close()
    for (_, ra, ia), (_, rb, ib) in zip(alone, pooled):  # what differs, if anything
        assert ra == rb
        assert sorted(ia) == sorted(ib) and all(ia[k] == ib[k] for k in ia), "the images differ"
    assert [h for h, *_ in pooled] == [h for h, *_ in alone]
    # the worlds really served several episodes: restored from saved states, built again for a scene
    assert stats["restored"] >= len(ids_seeds) and stats["jobs"] > stats["kept"]
    return alone, stats


# two episodes of one scene (other fault draws) and one of another, a step of each in turn
_IDS = [("general_easy/2", 0), ("general_easy/2", 1), ("spatial_relationship/1", 0)]
_SHORT = [("amount_ambiguity/1", 0), ("amount_ambiguity/1", 1), ("amount_ambiguity/10", 0)]  # 7 steps each


@pytest.mark.parametrize("faults", [{}, FAULTS], ids=["no-faults", "faults"])
def test_symbolic_episodes_through_a_pool_of_one_world(builtin, faults):
    alone, _ = _compare(builtin, "symbolic", "fast", _IDS, faults, None, 1)
    assert all(r["episode"]["success"] for _, r, _ in alone) or faults


@pytest.mark.parametrize("faults,size", [({}, 2), (FAULTS, 1)], ids=["no-faults", "faults"])
def test_mujoco_fast_episodes_through_a_pool_give_the_same_trajectories(builtin, faults, size):
    """Two worlds: one per scene, restored between its two episodes. One world: built again for
    the other scene at every turn, then restored."""
    alone, stats = _compare(builtin, "mujoco", "fast", _SHORT, faults, (96, 54), size)
    assert stats["built"] == 2 if size == 2 else stats["built"] > 3
    if faults:
        assert any(r["injected"] for _, r, _ in alone)  # faults struck


@pytest.mark.slow  # full physics: ~1 s per skill, three episodes twice
@pytest.mark.parametrize("faults", [{}, FAULTS], ids=["no-faults", "faults"])
def test_mujoco_full_episodes_through_a_pool_give_the_same_trajectories(builtin, faults):
    _compare(builtin, "mujoco", "full", _IDS, faults, (96, 54), 2)


def test_a_world_without_save_and_restore_is_not_pooled(builtin):
    class Plain:
        takes_faults = renders = records_video = False
        run_settings = ()

    assert not world_pool.pooled(Plain)
    task = builtin.tasks[0]
    assert not isinstance(world_for("symbolic", task, {}, video=False), PooledWorld)  # no pool active
    with world_pool.serving(1):
        w = world_for("symbolic", task, {}, video=False)
        assert isinstance(w, PooledWorld) and w.state == create_for_run("symbolic", task, {}).state
        w.close()
        assert not isinstance(world_for("symbolic", task, {}, video=True), PooledWorld)


def test_an_error_in_a_pooled_world_is_the_episodes(builtin):
    pool = WorldPool(1)
    try:
        w = pool.world("symbolic", builtin.tasks[0], {})
        with pytest.raises(ZeroDivisionError):
            pool.run(w, lambda world: 1 / 0)
        w.close()
        other = pool.world("symbolic", builtin.tasks[1], {})
        assert other.reset() == create_for_run("symbolic", builtin.tasks[1], {}).state
    finally:
        pool.close()


def test_the_pools_size_comes_from_the_cores_or_quarc_worlds(monkeypatch):
    from quarc.errors import QuarcError

    monkeypatch.delenv("QUARC_WORLDS", raising=False)
    assert world_pool.pool_size(2) == 0  # off unless asked for: a world per episode
    monkeypatch.setenv("QUARC_WORLDS", "auto")
    assert world_pool.pool_size(2) == 2 and world_pool.pool_size(0) == 1
    monkeypatch.setenv("QUARC_WORLDS", "3")
    assert world_pool.pool_size(2) == 3
    monkeypatch.setenv("QUARC_WORLDS", "0")
    assert world_pool.pool_size(2) == 0 and world_pool.activate(0) is None  # a world per episode
    monkeypatch.setenv("QUARC_WORLDS", "many")
    with pytest.raises(QuarcError, match="QUARC_WORLDS"):
        world_pool.pool_size(2)
