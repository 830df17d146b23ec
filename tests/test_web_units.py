"""The web app's pure parts: plan alignment, the path guard, redaction, the bind policy, live
files, the run view, and the human planner's desk (no server, no browser)."""

import json
import os
import threading
import time
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from quarc.apps.web.compare import align, compare_rows, first_divergence, tally
from quarc.apps.web.guard import inside, media_type
from quarc.eval.pages.redact import public_config
from quarc.apps.web.runs import Run, discover, resolve
from quarc.apps.web.server import check_bind, is_loopback
from quarc.errors import QuarcError
from quarc.eval.live import LiveEpisode, live_episodes, process_alive, read_live_episode, run_marker

SKILLS = ["grasp_spoon", "scoop", "drop_food", "move_to_red_bowl", "move_to_white_bowl", "DONE"]


# --- alignment ------------------------------------------------------------------------------
def test_first_divergence_of_hand_made_plans():
    ref = ["move_to_white_bowl", "pull_bowl_closer", "grasp_spoon", "DONE"]
    assert first_divergence(ref, ref) is None
    assert first_divergence(ref, ["grasp_spoon", "DONE"]) == 1
    assert first_divergence(ref, ref[:2] + ["scoop", "DONE"]) == 3
    assert first_divergence(ref, ref[:3]) == 4  # one plan simply ends there
    assert first_divergence([], []) is None
    steps = align(ref, ref[:2])
    assert [s.index for s in steps] == [1, 2, 3, 4]
    assert steps[2].a == "grasp_spoon" and steps[2].b is None and not steps[2].same


plans = st.lists(st.sampled_from(SKILLS), max_size=12)


@given(plans, plans)
def test_alignment_properties(a, b):
    steps = align(a, b)
    assert len(steps) == max(len(a), len(b))
    assert [s.a for s in steps if s.a is not None] == a and [s.b for s in steps if s.b is not None] == b
    d = first_divergence(a, b)
    assert (d is None) == (a == b)
    if d is not None:
        assert a[: d - 1] == b[: d - 1]
        assert not steps[d - 1].same
    assert first_divergence(b, a) == d


def test_compare_rows_matches_task_and_seed():
    def row(task, seed, plan, ok):
        return {"task": task, "seed": seed, "category": "Collision Avoidance", "plan": plan, "success": ok, "planner": "p"}

    a = [row("obstacles/1", 0, ["scoop", "DONE"], True), row("obstacles/2", 0, ["DONE"], False), row("obstacles/3", 0, [], False)]
    b = [row("obstacles/1", 0, ["scoop", "stir"], False), row("obstacles/2", 0, ["DONE"], True), row("obstacles/1", 1, [], True)]
    pairs, only_a, only_b = compare_rows(a, b)
    assert [(c.task, c.divergence) for c in pairs] == [("obstacles/1", 2), ("obstacles/2", None)]
    assert [r["task"] for r in only_a] == ["obstacles/3"] and [(r["task"], r["seed"]) for r in only_b] == [("obstacles/1", 1)]
    assert tally(pairs) == {"both": 0, "only A": 1, "only B": 1, "neither": 0, "error": 0, "same plan": 1}


# --- the path guard -------------------------------------------------------------------------
@pytest.fixture
def folder(tmp_path):
    run = tmp_path / "run"
    (run / "images" / "ep").mkdir(parents=True)
    (run / "images" / "ep" / "step_01.png").write_bytes(b"\x89PNG")
    (run / ".hidden").write_text("x")
    (tmp_path / "secret.txt").write_text("outside")
    (run / "out_link.txt").symlink_to(tmp_path / "secret.txt")
    (run / "in_link.png").symlink_to(run / "images" / "ep" / "step_01.png")
    (run / "dir_link").symlink_to(tmp_path)
    return run


def test_guard_serves_files_inside_and_refuses_the_rest(folder):
    assert inside(folder, "images/ep/step_01.png") == (folder / "images/ep/step_01.png").resolve()
    assert inside(folder, "images/./ep/step_01.png") is not None
    assert inside(folder, "in_link.png") is not None  # a link that stays inside
    for bad in ["", "..", "../secret.txt", "images/../../secret.txt", "/etc/passwd", str(folder.parent / "secret.txt"),
                "out_link.txt", "dir_link/secret.txt", ".hidden", "images", "images/ep/missing.png",
                "images\\..\\..\\secret.txt", "a\x00b", "%2e%2e/secret.txt"]:
        assert inside(folder, bad) is None, bad
    assert media_type(Path("x.PNG")) == "image/png" and media_type(Path("x.html")) is None and media_type(Path("x.svg")) is None


segments = st.sampled_from(["..", ".", "images", "ep", "step_01.png", "secret.txt", "out_link.txt", "dir_link",
                            ".hidden", "%2e%2e", "", "\\..", "in_link.png", "/", "~"])


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])  # read only
@given(st.lists(segments, min_size=1, max_size=6), st.booleans())
def test_guard_never_leaves_the_folder(folder, parts, absolute):
    rel = ("/" if absolute else "") + "/".join(parts)
    got = inside(folder, rel)
    if got is not None:
        assert got.is_file() and got.is_relative_to(folder.resolve())
        assert got.read_bytes() == b"\x89PNG"  # the only regular file inside


# --- redaction and binding ------------------------------------------------------------------
def test_public_config_masks_secrets_and_keeps_the_rest():
    rec = {"config": {"model": "gpt-4o", "base_url": "https://user:hunter2@api.example.com/v1?api_key=abc123",
                      "model_options": {"api_key": "sk-live-0123456789abcdef", "key_env": "MY_KEY", "timeout": 5,
                                        "headers": {"Authorization": "Bearer tok_ABCDEFGHIJKLMNOP"}},
                      "note": "called with sk-proj-ABCDEF0123456789xyz"},
           "api_key_set": True, "git_revision": "0123456789abcdef0123456789abcdef01234567+dirty"}
    text = json.dumps(public_config(rec))
    for secret in ("hunter2", "sk-live-0123456789abcdef", "tok_ABCDEFGHIJKLMNOP", "sk-proj-ABCDEF0123456789xyz", "abc123"):
        assert secret not in text, secret
    pub = public_config(rec)
    assert pub["config"]["model"] == "gpt-4o" and pub["config"]["model_options"]["key_env"] == "MY_KEY"
    assert pub["config"]["model_options"]["timeout"] == 5 and pub["api_key_set"] is True
    assert pub["git_revision"] == rec["git_revision"]
    assert pub["config"]["base_url"].startswith("https://api.example.com/v1")


def test_bind_policy():
    for host in ("127.0.0.1", "127.0.0.2", "localhost", "::1"):
        assert is_loopback(host)
        check_bind(host, allow_remote=False)
    for host in ("0.0.0.0", "::", "192.168.1.5", "example.com"):
        assert not is_loopback(host)
        with pytest.raises(QuarcError, match="--allow-remote"):
            check_bind(host, allow_remote=False)
        check_bind(host, allow_remote=True)


# --- live files and the run view ------------------------------------------------------------
class _Step:
    def __init__(self, i, skill):
        self.i, self.skill = i, skill

    def to_dict(self):
        return {"index": self.i, "skill": self.skill, "outcome": {"effect": f"did {self.skill}", "feasible": True}}


def _eval_row(**fields) -> dict:
    """A complete eval row (what quarc eval writes; quarc.eval.rows checks every row read)."""
    return {"category": "Collision Avoidance", "planner": "oracle", "model": None, "seed": 0, "reasons": [], "steps": 8,
            "model_calls": 0, "tokens": 0, "cost_usd": None, "wall_s": 0.1, "trace": None, "plan": ["DONE"],
            "done": True, **fields}


def _write_run(folder: Path, total=2, rows=()):
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "config.json").write_text(json.dumps({"config": {"tasks": "quarc", "planners": ["oracle"], "sim": "symbolic"},
                                                    "episodes": total}))
    (folder / "results.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))


def test_live_episode_is_readable_while_written_and_gone_when_done(tmp_path):
    live = LiveEpisode(tmp_path, "oracle/obstacles/1/0", {"task": "obstacles/1", "planner": "oracle", "seed": 0})
    live.step(_Step(1, "grasp_spoon"))
    with live.path.open("a") as f:
        f.write('{"index": 2, "sk')  # a torn line being written
    head, steps = read_live_episode(live.path)
    assert head["episode"] == "oracle/obstacles/1/0" and [s["skill"] for s in steps] == ["grasp_spoon"]
    assert process_alive(head) is True
    assert [h["task"] for h, _ in live_episodes(tmp_path)] == ["obstacles/1"]
    live.close()
    assert not live.path.exists() and live_episodes(tmp_path) == []


def test_run_view_status_progress_and_stale_live_files(tmp_path):
    row = _eval_row(task="obstacles/1", success=True, trace="traces/oracle__obstacles__1__0.json")
    run = tmp_path / "runs" / "a"
    _write_run(run, total=2, rows=[row])
    assert Run("a", run).status == "stopped"
    with run_marker(run, total=2, done=1, workers=1):
        live = LiveEpisode(run, "oracle/obstacles/2/0", {"task": "obstacles/2", "planner": "oracle", "seed": 0})
        live.step(_Step(1, "grasp_spoon"))
        view = Run("a", run)
        assert view.status == "running" and [lv.episode for lv in view.live] == ["oracle/obstacles/2/0"]
        p = view.progress(now=time.time() + 10)
        assert p["done"] == 1 and p["left"] == 1 and p["running"] == 1 and p["eta_s"] is None  # nothing new yet
        live.close(remove=False)
    # a live file whose process is gone is stale, as is one whose episode has a row
    text = live.path.read_text().replace(f'"pid": {os.getpid()}', '"pid": 999999999')
    live.path.write_text(text)
    stale = LiveEpisode(run, "oracle/obstacles/1/0", {"task": "obstacles/1", "planner": "oracle", "seed": 0})
    view = Run("a", run)
    assert view.status == "stopped" and view.live == []
    stale.close()
    assert view.row("oracle__obstacles__1__0")["task"] == "obstacles/1" and view.row("nope") is None
    assert view.trace(dict(row, trace="../../../etc/passwd")) is None


def test_run_progress_eta_from_the_marker(tmp_path):
    rows = [_eval_row(task=f"obstacles/{i}", success=i % 2 == 0) for i in range(1, 4)]
    run = tmp_path / "r"
    _write_run(run, total=7, rows=rows[:1])
    with run_marker(run, total=7, done=1, workers=1):
        (run / "results.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
        p = Run("r", run).progress(now=time.time() + 20.0)
    assert p["done"] == 3 and p["left"] == 4 and p["success"] == 1
    assert 38.0 <= p["eta_s"] <= 42.0  # 2 episodes in ~20 s, 4 left


def test_discover_and_resolve(tmp_path):
    _write_run(tmp_path / "runs" / "demo" / "cot")
    _write_run(tmp_path / "runs" / "demo" / "oracle")
    _write_run(tmp_path / "runs" / "x")
    (tmp_path / "runs" / "x" / "traces").mkdir()
    _write_run(tmp_path / "runs" / ".hidden")
    (tmp_path / "runs" / "notarun").mkdir()
    (tmp_path / "runs" / "notarun" / "config.json").write_text("[1, 2]")
    (tmp_path / "runs" / "link").symlink_to(tmp_path / "runs" / "x")
    runs = discover(tmp_path / "runs")
    assert list(runs) == ["demo/cot", "demo/oracle", "x"]
    assert resolve(runs, "demo/cot/episodes/a.html") == ("demo/cot", "episodes/a.html")
    assert resolve(runs, "demo/cot") == ("demo/cot", "")
    assert resolve(runs, "demo") is None and resolve(runs, "xy/z") is None
    assert list(discover(tmp_path / "runs" / "x")) == ["x"]  # a run folder itself
    assert discover(tmp_path / "missing") == {}


# --- the human planner's desk ---------------------------------------------------------------
def _play(task, answer_for, sim="symbolic"):
    """Run one human episode in a thread; ``answer_for(turn)`` plays the person."""
    from quarc.eval.episode import run_episode
    from quarc.planners.human import Desk, HumanPlanner
    from quarc.world.worlds import make_world

    desk = Desk()
    desk.attach()
    result = {}
    t = threading.Thread(target=lambda: result.setdefault("ep", run_episode(task, HumanPlanner(desk), make_world(sim, task))))
    t.start()
    seen = []
    while t.is_alive():
        snap = desk.snapshot()
        if snap["phase"] == "waiting" and (not seen or seen[-1].number != snap["turn"].number):
            turn = snap["turn"]
            seen.append(turn)
            assert desk.choose(turn.number + 1, turn.skills[0]) == "that choice was for an earlier turn"
            assert desk.choose(turn.number, "fly") is not None
            skill = answer_for(turn)
            assert desk.choose(turn.number, skill) is None
            assert desk.choose(turn.number, skill) is not None  # answered once only
        time.sleep(0.005)
    t.join()
    return result["ep"], seen


def test_human_planner_checks_affordance_like_cot_sc_sa(builtin):
    task = builtin.get("obstacles/1")
    plan = iter(["grasp_spoon"] + list(task.answer))  # the first choice is blocked by the white bowl
    ep, turns = _play(task, lambda turn: next(plan))
    assert ep.verdict.success and ep.plan == list(task.answer)
    first, second = turns[0], turns[1]
    assert first.step == second.step == 1 and first.rejected == ()
    assert second.rejected[0]["skill"] == "grasp_spoon" and not second.rejected[0]["feasible"]
    assert "In iteration 1, Cannot do grasp_spoon" in second.prompt  # the same feedback text as cot-sc-sa
    assert first.object_list == repr(task.object_list()) and first.instruction == task.instruction
    assert f"Instruction: {task.instruction}" in first.prompt and first.labels[0].startswith("A. ")
    tr = ep.steps[0].trace
    assert tr["replans"] == 1 and [a["feasible"] for a in tr["affordance"]] == [False, True]
    assert ep.steps[0].stats.replans == 1 and ep.stats.replans == 1  # what its row counts
    assert turns[-1].history[0] == ("move_to_white_bowl", ep.steps[0].outcome.effect)


def test_human_planner_without_a_person_is_a_recorded_failure(builtin):
    from quarc.eval.episode import run_episode
    from quarc.planners.human import Desk, HumanPlanner

    ep = run_episode(builtin.get("obstacles/1"), HumanPlanner(Desk()))
    assert not ep.verdict.success and "needs a person" in ep.error


def test_a_human_run_plays_at_the_desk_it_is_handed_and_no_other(builtin, tmp_path):
    """The serving command makes the desk and hands it to the run (no desk of the process): the
    run's human planner plays there; a run handed none records that it needs a person."""
    from quarc.eval.runner import EvalConfig, run_eval
    from quarc.planners.human import Desk

    def cfg(name):
        return EvalConfig(tasks="quarc", planners=["human"], task_ids=["distance/1"], sim="symbolic", image_size=None,
                          out=str(tmp_path / name), progress=False, cache="off")

    desk, idle = Desk(), Desk()
    desk.attach()
    idle.attach()  # a second desk, attended too: nothing of the run may reach it
    plan = iter(builtin.get("distance/1").answer)
    t = threading.Thread(target=run_eval, args=(cfg("played"),), kwargs={"log": lambda m: None, "desk": desk})
    t.start()
    last = None
    while t.is_alive():
        snap = desk.snapshot()
        if snap["phase"] == "waiting" and snap["turn"].number != last:
            last = snap["turn"].number
            assert desk.choose(last, next(plan)) is None
        time.sleep(0.005)
    t.join()
    row = json.loads((tmp_path / "played" / "results.jsonl").read_text())
    assert row["planner"] == "human" and row["success"] and not row["error"]
    assert idle.snapshot()["episode"] == 0 and desk.snapshot()["episode"] == 1
    run_eval(cfg("alone"), log=lambda m: None)
    row = json.loads((tmp_path / "alone" / "results.jsonl").read_text())
    assert not row["success"] and "needs a person" in row["error"]


def test_bench_live_measures_both_ways():
    from quarc.apps.web.bench import bench_live

    res = bench_live(repeats=1)
    assert res["steps"] == 47 and res["bytes_per_step"] > 0 and res["ms_per_step_with"] > 0


def test_play_says_the_run_is_finished_once_no_episode_is_left(tmp_path):
    """Between a human run's last row and the end of its writer (summary, plots, report), the
    verdict page says the run is finished, not that a next episode is coming."""
    pytest.importorskip("starlette")
    from starlette.testclient import TestClient

    from quarc.apps.web.app import create_app
    from quarc.eval.runner import EvalConfig, run_eval

    out = tmp_path / "human"
    run_eval(EvalConfig(tasks="quarc", planners=["reference"], task_ids=["distance/1"], sim="symbolic",
                        image_size=None, out=str(out), progress=False, cache="off"), log=lambda m: None)
    rows = [dict(json.loads(x), planner="human") for x in (out / "results.jsonl").read_text().splitlines()]
    (out / "results.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))

    class Desk:  # the desk as it is while the last episode's verdict is written
        def snapshot(self):
            return {"phase": "executing", "turn": None, "episode": 1, "task_id": "distance/1", "planner": "human", "last": None,
                    "attached": True}

    client = TestClient(create_app(out, desk=Desk(), play_run="human"), base_url="http://127.0.0.1")
    with run_marker(out, 1, 0, 1):  # the writer is still at work
        r = client.get("/play?part=live")
    assert r.status_code == 200 and 'id="verdict"' in r.text
    assert "The run is finished:" in r.text and "next episode" not in r.text
    assert r.headers["X-Quarc-Live"] == "0"  # nothing more to wait for
    # the person's last episode while the run goes on with another planner: no next episode is said
    rec = json.loads((out / "config.json").read_text())
    rec["config"]["planners"], rec["episodes"] = ["human", "reference"], 2
    (out / "config.json").write_text(json.dumps(rec))
    with run_marker(out, 2, 0, 1):
        r = client.get("/play?part=live")
    assert "Your episodes are done" in r.text and "next episode" not in r.text
    assert r.headers["X-Quarc-Live"] == "1"  # the run's end is still to come


def test_playing_from_the_index_is_offered_only_on_loopback_and_from_the_apps_own_page(tmp_path):
    pytest.importorskip("starlette")
    from starlette.testclient import TestClient

    from quarc.apps.web.app import create_app
    from quarc.planners.human import Desk

    desk = Desk()
    body = {"tasks": "quarc", "task": "distance/1", "sim": "symbolic"}
    remote = TestClient(create_app(tmp_path, remote=True, launcher=desk), base_url="http://192.0.2.7")
    assert 'id="launch-off"' in remote.get("/").text and 'id="launch"' not in remote.get("/").text
    assert remote.post("/play/start", data=dict(body, csrf=remote.app.state.web.csrf)).status_code == 403
    local = TestClient(create_app(tmp_path, launcher=desk), base_url="http://127.0.0.1")
    assert 'id="launch"' in local.get("/").text
    assert local.post("/play/start", data=dict(body, csrf="stale")).status_code == 403
    foreign = local.post("/play/start", data=dict(body, csrf=local.app.state.web.csrf),
                         headers={"Origin": "http://evil.example"})
    assert foreign.status_code == 403
    bad = local.post("/play/start", data=dict(body, task="distance/99", csrf=local.app.state.web.csrf),
                     follow_redirects=False)
    assert bad.status_code == 303 and "did%20you%20mean" in bad.headers["location"]
    assert not (tmp_path / "play").exists() and local.app.state.web.play_thread is None  # nothing started
    plain = TestClient(create_app(tmp_path), base_url="http://127.0.0.1")  # eval --serve, play: no form
    assert 'id="launch"' not in plain.get("/").text and plain.post("/play/start", data=body).status_code == 404
