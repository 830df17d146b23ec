"""A pool of worlds shared by the episodes in flight (quarc.eval.pool): an episode saved between
two steps and restored into a world that served others in between goes on exactly as in a world
of its own: the same rows, steps, outcomes, faults struck, states and image bytes."""

import hashlib
import json
import os
import signal
import time

import pytest

from row_helpers import untimed

from quarc.eval import pool as world_pool
from quarc.eval.episode import EpisodeLoop
from quarc.eval.pool import PooledWorld, WorldPool, make_world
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


def _compare(builtin, kind, physics, ids_seeds, faults, image_size, size, processes=False):
    eps = _episodes(builtin, ids_seeds, faults)
    settings = {"physics": physics}
    alone = _run(eps, lambda t: create_for_run(kind, t, settings), image_size)
    pool = WorldPool(size, processes=processes)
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


@pytest.mark.parametrize("faults", [{}, FAULTS], ids=["no-faults", "faults"])
def test_symbolic_episodes_through_a_pool_of_one_simulator_process(builtin, faults):
    _compare(builtin, "symbolic", "fast", _IDS, faults, None, 1, processes=True)


@pytest.mark.parametrize("processes", [False, True], ids=["threads", "processes"])
@pytest.mark.parametrize("faults,size", [({}, 2), (FAULTS, 1)], ids=["no-faults", "faults"])
def test_mujoco_fast_episodes_through_a_pool_give_the_same_trajectories(builtin, faults, size, processes):
    """Two worlds: one per scene, restored between its two episodes. One world: built again for
    the other scene at every turn, then restored. In the pool's threads, or each world in a
    simulator process (its states, fault plans, images and results pickled both ways)."""
    alone, stats = _compare(builtin, "mujoco", "fast", _SHORT, faults, (96, 54), size, processes)
    assert stats["built"] == 2 if size == 2 else stats["built"] > 3
    if faults:
        assert any(r["injected"] for _, r, _ in alone)  # faults struck


@pytest.mark.slow  # full physics: ~1 s per skill, three episodes twice
@pytest.mark.parametrize("processes", [False, True], ids=["threads", "processes"])
@pytest.mark.parametrize("faults", [{}, FAULTS], ids=["no-faults", "faults"])
def test_mujoco_full_episodes_through_a_pool_give_the_same_trajectories(builtin, faults, processes):
    _compare(builtin, "mujoco", "full", _IDS, faults, (96, 54), 2, processes)


def test_a_world_without_save_and_restore_is_not_pooled(builtin):
    class Plain:
        takes_faults = renders = records_video = False
        run_settings = ()

    assert not world_pool.pooled(Plain)
    task = builtin.tasks[0]
    assert not isinstance(make_world(None, "symbolic", task, {}, video=False), PooledWorld)  # no pool
    pool = WorldPool(1)
    try:
        w = make_world(pool, "symbolic", task, {}, video=False)
        assert isinstance(w, PooledWorld) and w.state == create_for_run("symbolic", task, {}).state
        w.close()
        assert not isinstance(make_world(pool, "symbolic", task, {}, video=True), PooledWorld)
    finally:
        pool.close()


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


def test_an_error_in_a_simulator_process_is_the_episodes_with_where_it_came_from(builtin):
    pool = WorldPool(1, processes=True)
    try:
        w = pool.world("symbolic", builtin.tasks[0], {})
        with pytest.raises(AttributeError) as e:
            pool.run(w, "no_such_call")
        assert any("in the simulator process" in n and "no_such_call" in n for n in e.value.__notes__)
        w.close()
        other = pool.world("symbolic", builtin.tasks[1], {})  # the same process, its world built again
        assert other.reset() == create_for_run("symbolic", builtin.tasks[1], {}).state
        with pytest.raises(Exception, match="pickle"):  # a function cannot travel to the process
            pool.run(other, lambda world: world.layout)
    finally:
        pool.close()


def _kill_simulators(pool) -> list[int]:
    pids = [s.host.pid for s in pool._slots if s.host.pid is not None]
    for pid in pids:
        os.kill(pid, signal.SIGKILL)
    for s in pool._slots:
        if s.host.pid is not None:
            s.host._proc.wait(10)
    return pids


def test_a_killed_simulator_process_ends_the_episodes_whose_state_it_held_and_no_other(builtin):
    """The episode whose world was in a killed simulator process gets an error (its state is
    gone), whether it asks next or another episode takes the world first; an episode whose state
    was saved goes on as in a world of its own, and new episodes get a new process."""
    tasks = {t.id: t for t in builtin.tasks}
    a_task, b_task = tasks["general_easy/2"], tasks["spatial_relationship/1"]
    pool = WorldPool(1, processes=True)
    try:
        a = pool.world("symbolic", a_task, {})
        a.reset()
        assert _kill_simulators(pool)
        with pytest.raises(world_pool.SimulatorEnded, match="exit code -9"):
            a.execute(a_task.answer[0])
        a.close()

        b = pool.world("symbolic", b_task, {})  # a new process
        b.reset()
        b_alone = create_for_run("symbolic", b_task, {})
        b_alone.reset()
        b.execute(b_task.answer[0]), b_alone.execute(b_task.answer[0])
        c = pool.world("symbolic", a_task, {})  # takes the world: b's state saved first
        c.reset()
        _kill_simulators(pool)
        d = pool.world("symbolic", a_task, {})  # its world would have held c's state: c's is lost
        assert d.reset() == create_for_run("symbolic", a_task, {}).state
        with pytest.raises(world_pool.SimulatorEnded, match="cannot go on"):
            c.check(a_task.answer[0])
        assert b.execute(b_task.answer[1]) == b_alone.execute(b_task.answer[1])  # restored from its saved state
        assert b.state == b_alone.state
    finally:
        pool.close()
    assert all(s.host.pid is None for s in pool._slots)  # every simulator process ended


def test_a_script_without_a_main_guard_gets_simulator_processes_that_do_not_run_it(tmp_path):
    """A simulator process is a fresh interpreter (python -m quarc.eval.simulator), not a spawn
    of the caller: a user's script with no ``if __name__ == "__main__"`` is not run again in it."""
    import subprocess
    import sys

    script = tmp_path / "sweep.py"
    script.write_text(
        "from quarc.eval.pool import WorldPool\n"
        "from quarc.suites import load_tasks\n"
        "print('script ran', flush=True)\n"
        "pool = WorldPool(2, processes=True)\n"
        "tasks = load_tasks('quarc').tasks[:3]\n"
        "worlds = [pool.world('symbolic', t, {}) for t in tasks]\n"
        "print(sum(1 for w in worlds if w.reset() is not None), 'reset', flush=True)\n"
        "pool.close()\n")
    root = os.path.dirname(os.path.dirname(os.path.abspath(world_pool.__file__)))
    out = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=120, cwd=tmp_path,
                         env={**os.environ, "PYTHONPATH": os.path.dirname(root)})
    assert out.returncode == 0, out.stderr
    assert out.stdout.splitlines() == ["script ran", "3 reset"]


def test_the_simulator_module_is_not_a_command():
    from quarc.eval import simulator

    assert simulator.main([]) == 2 and simulator.main(["x"]) == 2


@pytest.mark.parametrize("processes", [True, False], ids=["processes", "threads"])
def test_a_thread_waiting_on_a_simulator_process_lets_its_gate_slot_go(builtin, processes):
    """With a gate of one slot: a thread whose world computes in a simulator process lets the
    slot go meanwhile (another thread takes it while the call is under way); one whose world
    computes on the pool's thread keeps it (that thread computes for it)."""
    import threading

    from quarc import gate

    pool, g = WorldPool(1, processes=processes), gate.Gate(1)
    inside, finished = threading.Event(), threading.Event()

    def slow(world):  # (threads only: a function does not travel to a process)
        time.sleep(1.0)
        return world.layout

    def episode():
        with g.held():
            inside.set()
            pool.world("symbolic", builtin.tasks[0], {}) if processes else pool.run(w, slow)
            finished.set()

    try:
        w = None if processes else pool.world("symbolic", builtin.tasks[0], {})
        t = threading.Thread(target=episode)
        t.start()
        assert inside.wait(10)
        got = g._sem.acquire(timeout=10 if processes else 0.3)
        if got:  # (the thread cannot have finished: it needs the slot back first)
            assert not finished.is_set()
            g._sem.release()
        t.join(20)
        assert got == processes and finished.is_set()
    finally:
        pool.close()


def test_the_pools_size_comes_from_the_cores_or_quarc_worlds(monkeypatch):
    from quarc.errors import QuarcError

    monkeypatch.delenv("QUARC_WORLDS", raising=False)
    assert world_pool.pool_size(2) == 0  # off unless asked for: a world per episode
    monkeypatch.setenv("QUARC_WORLDS", "auto")
    assert world_pool.pool_size(2) == 2 and world_pool.pool_size(0) == 1
    assert world_pool.pool_size(2, processes=True) == 3  # simulator processes: one more than the cores
    monkeypatch.setenv("QUARC_WORLDS", "3")
    assert world_pool.pool_size(2) == 3
    monkeypatch.setenv("QUARC_WORLDS", "0")
    assert world_pool.pool_size(2) == 0  # a world per episode
    monkeypatch.setenv("QUARC_WORLDS", "many")
    with pytest.raises(QuarcError, match="QUARC_WORLDS"):
        world_pool.pool_size(2)


@pytest.mark.parametrize("variable", ["QUARC_WORLDS", "QUARC_POOL", "QUARC_SLOTS"])  # (the pool; the gate, quarc.gate)
def test_a_run_with_a_bad_pool_or_gate_setting_is_refused_before_its_folder_is_made(tmp_path, monkeypatch, variable):
    from quarc.errors import QuarcError
    from quarc.eval.runconfig import EvalConfig
    from quarc.eval.runner import run_eval

    monkeypatch.setenv(variable, "many")
    with pytest.raises(QuarcError, match=variable):
        run_eval(EvalConfig(tasks="quarc", planners=["oracle"], sim="symbolic", limit=1, out=str(tmp_path / "run"),
                            progress=False), log=lambda m: None)
    assert not (tmp_path / "run").exists()


def test_process_size_refuses_a_bad_quarc_worlds_even_with_one_episode_in_flight(monkeypatch):
    from quarc.errors import QuarcError

    monkeypatch.setenv("QUARC_WORLDS", "-2")
    with pytest.raises(QuarcError, match="QUARC_WORLDS"):
        world_pool.process_size(1, threaded=False)  # no pool would be made: still not ignored
    monkeypatch.setenv("QUARC_WORLDS", "auto")
    assert world_pool.process_size(1, threaded=False) == 0 and world_pool.process_size(1, True, cores=1) == 1


def _paraphrased(builtin, tid):
    from quarc.suites.variants import expand

    base = {t.id: t for t in builtin.tasks}[tid]
    variants = expand(base, paraphrases=2)
    assert len({v.instruction for v in variants}) == len(variants) >= 2 and len({v.bowls for v in variants}) == 1
    return variants


def test_paraphrases_of_a_task_share_a_pooled_world(builtin):
    """The pool's worlds are built for a scene (the bowls), not for a task: the phrasings of one
    task and their seeds take turns in one MuJoCo world, built once and restored between them,
    and each goes on as in a world of its own."""
    variants = _paraphrased(builtin, "amount_ambiguity/1")
    def episodes():  # (a fault plan draws as the episode goes: each run gets new ones)
        return [(t, s, FaultPlan(dict(FAULTS), s, t.id)) for t in variants for s in (0, 1)]

    settings = {"physics": "fast"}
    keys = {world_pool.scene_key("mujoco", t, settings) for t in variants}
    assert len(keys) == 1 and world_pool.scene_key("mujoco", builtin.tasks[0], settings) not in keys
    alone = _run(episodes(), lambda t: create_for_run("mujoco", t, settings), (96, 54))
    pool = WorldPool(1)
    try:
        pooled = _run(episodes(), lambda t: pool.world("mujoco", t, settings), (96, 54))
        stats = dict(pool.stats)
    finally:
        pool.close()
    assert [h for h, *_ in pooled] == [h for h, *_ in alone]
    assert stats["built"] == 1 and stats["restored"] >= 2 * len(variants)
    assert any(r["injected"] for _, r, _ in alone)  # faults struck


def test_a_run_with_a_pool_schedules_a_scenes_episodes_together(builtin):
    from quarc.eval.execute import by_scene
    from quarc.eval.results import episode_keys
    from quarc.eval.runconfig import EvalConfig

    a, b = _paraphrased(builtin, "amount_ambiguity/1"), _paraphrased(builtin, "general_easy/2")
    keys = episode_keys(["oracle", "reference"], a + b, [0, 1])  # planner by planner, seed by seed
    cfg = EvalConfig(tasks="quarc", planners=["oracle", "reference"], sim="symbolic", seeds=[0, 1])
    order = by_scene(cfg, keys, a + b)
    assert sorted(order) == sorted(keys)  # the same episodes
    assert [k.task in {t.id for t in a} for k in order] == [True] * (4 * len(a)) + [False] * (4 * len(b))
    assert [k for k in order if k.task.startswith("general")] == [k for k in keys if k.task.startswith("general")]


def _eval_rows(server, out, **kw) -> list[dict]:
    """The rows (untimed, in a fixed order) of a ``cot-sc-sa`` eval against the reference
    ``server``: one task per category, symbolic, no images, unless ``kw`` says otherwise."""
    from quarc.apps.reference_server import MODEL_NAME
    from quarc.eval.results import read_results
    from quarc.eval.runconfig import EvalConfig
    from quarc.eval.runner import run_eval

    base = dict(tasks="quarc", planners=["cot-sc-sa"], model=MODEL_NAME, base_url=server.url,
                model_options={"max_retries": 0}, cache="off", sim="symbolic", image_size=None, limit=1,
                out=str(out), progress=False)
    run_eval(EvalConfig(**{**base, **kw}), log=lambda m: None)
    got = [untimed(r) for r in read_results(out / "results.jsonl")]
    return sorted(got, key=lambda r: json.dumps(r, sort_keys=True))


def _served(monkeypatch) -> list:
    """The task ids of the episodes whose world a pool serves, as they ask (WorldPool.world watched)."""
    served = []
    world = WorldPool.world
    monkeypatch.setattr(WorldPool, "world", lambda self, *a: served.append(a[1].id) or world(self, *a))
    return served


def test_an_eval_with_a_pool_gives_the_rows_of_one_without(reference_server, tmp_path, monkeypatch):
    """quarc eval with episodes in flight against a model server and $QUARC_WORLDS=1, three seeds
    and faults: the rows of the run without a pool."""
    def rows(out):
        return _eval_rows(reference_server, tmp_path / out, seeds=[0, 1, 2], concurrency=6,
                          faults={"scoop-empty": 0.5})

    served = _served(monkeypatch)
    monkeypatch.delenv("QUARC_WORLDS", raising=False)
    own = rows("own")
    assert not served
    monkeypatch.setenv("QUARC_WORLDS", "1")
    pooled = rows("pooled")
    assert len(served) == 15  # every episode's world was the pool's
    assert own == pooled and len(own) == 15 and any(r["injected"] for r in own)
    monkeypatch.setenv("QUARC_POOL", "processes")  # (the symbolic world prefers threads)
    assert rows("processes") == own and len(served) == 30


def test_ray_workers_with_a_pool_give_the_rows_of_a_local_run(reference_server, tmp_path, monkeypatch):
    """--backend ray with episodes in flight per Ray worker and $QUARC_WORLDS=1: each worker
    (an actor process) makes its own pool from the pickled worker; the rows are a local run's."""
    pytest.importorskip("ray")
    import pickle

    from quarc.eval.runconfig import EvalConfig
    from quarc.eval.worker import Worker

    sent = pickle.loads(pickle.dumps(Worker(EvalConfig(tasks="quarc", sim="symbolic"), worlds=3)))
    assert sent.worlds == 3 and sent._pool is None  # a worker process makes its own pool of that size
    monkeypatch.delenv("QUARC_WORLDS", raising=False)
    local = _eval_rows(reference_server, tmp_path / "local", seeds=[0, 1], concurrency=3)
    monkeypatch.setenv("QUARC_WORLDS", "1")
    ray_rows = _eval_rows(reference_server, tmp_path / "ray", seeds=[0, 1], concurrency=3, backend="ray", workers=2)
    assert len(local) == 10 and ray_rows == local


def test_unset_quarc_worlds_pools_only_where_worlds_of_their_own_would_not_fit(monkeypatch):
    """Without $QUARC_WORLDS a run gets a pool (one world per core) only when its episodes in
    flight, a world of the class's world_mb each, would take over half the machine's memory;
    $QUARC_WORLDS decides when set, 0 included; a world class that says nothing is never pooled
    by this rule."""
    from quarc.robot.world import MujocoWorld

    assert world_pool.physical_mb() > 0  # (this machine says)
    monkeypatch.delenv("QUARC_WORLDS", raising=False)
    monkeypatch.setattr(world_pool, "physical_mb", lambda: 16 * 1024)  # a 16 GB laptop
    mb = MujocoWorld.world_mb
    assert world_pool.process_size(1, True, cores=2, in_flight=32, world_mb=mb) == 0  # 4 GB of 16: worlds of their own
    assert world_pool.process_size(1, True, cores=2, in_flight=64, world_mb=mb) == 2  # 8.3 GB: over half
    assert world_pool.process_size(1, True, cores=2, in_flight=64, world_mb=mb, processes=True) == 3
    assert world_pool.process_size(1, False, cores=2, in_flight=64, world_mb=mb) == 0  # (one in flight: no pool)
    assert world_pool.process_size(1, True, cores=2, in_flight=10_000, world_mb=0.0) == 0  # symbolic: says nothing
    monkeypatch.setattr(world_pool, "physical_mb", lambda: None)
    assert world_pool.process_size(1, True, cores=2, in_flight=10_000, world_mb=mb) == 0
    monkeypatch.setattr(world_pool, "physical_mb", lambda: 16 * 1024)
    monkeypatch.setenv("QUARC_WORLDS", "0")
    assert world_pool.process_size(1, True, cores=2, in_flight=10_000, world_mb=mb) == 0  # asked for none


def test_a_large_run_gets_a_pool_by_itself(reference_server, tmp_path, monkeypatch):
    """quarc eval with $QUARC_WORLDS unset on a machine whose memory the worlds would overfill:
    the episodes' worlds are a pool's."""
    monkeypatch.delenv("QUARC_WORLDS", raising=False)
    monkeypatch.setattr(world_pool, "physical_mb", lambda: 64.0)  # 4 worlds of 130 MB would not fit in 32 MB
    monkeypatch.delenv("QUARC_POOL", raising=False)
    served = _served(monkeypatch)
    pools = []
    init = WorldPool.__init__
    monkeypatch.setattr(WorldPool, "__init__", lambda self, *a, **kw: pools.append(self) or init(self, *a, **kw))
    rows = _eval_rows(reference_server, tmp_path / "run", sim="mujoco", image_size=(64, 36), limit=None,
                      task_ids=["amount_ambiguity/1"], seeds=[0, 1], concurrency=4)
    assert len(served) == 2 and len(rows) == 2 and all(r["success"] for r in rows)
    assert [p.processes for p in pools] == [True]  # MuJoCo's worlds in simulator processes by default


def test_where_a_pools_worlds_run_comes_from_the_world_class_or_quarc_pool(monkeypatch):
    from quarc.errors import QuarcError
    from quarc.robot.world import MujocoWorld
    from quarc.world.symbolic import SymbolicWorld

    monkeypatch.delenv("QUARC_POOL", raising=False)
    assert world_pool.worlds_in_processes(MujocoWorld) and not world_pool.worlds_in_processes(SymbolicWorld)
    monkeypatch.setenv("QUARC_POOL", "threads")
    assert not world_pool.worlds_in_processes(MujocoWorld)
    monkeypatch.setenv("QUARC_POOL", "processes")
    assert world_pool.worlds_in_processes(SymbolicWorld)
    monkeypatch.setenv("QUARC_POOL", "process")
    with pytest.raises(QuarcError, match="did you mean 'processes'"):
        world_pool.worlds_in_processes(MujocoWorld)
