"""The web app in a real browser (Debian's chromium through Playwright) against the real
``quarc serve`` / ``quarc play`` / ``quarc eval --serve`` on a free loopback port.

``QUARC_SCREENSHOTS=docs/images python -m pytest tests/test_web_browser.py`` also rewrites two
screenshots of docs/web.md (web-runs.png, web-live.png); docs/screenshots.py makes the others.
"""

import http.client
import json
import re
import threading
import time
from pathlib import Path

import pytest

from web_helpers import GatedPlanner, browser_fixtures, sim_available, FAKE_KEY, Quarc, quarc, screenshot, tree, require_browser, server_fixture

pytestmark = require_browser()


SIM = "mujoco" if sim_available() else "symbolic"
browser, page = browser_fixtures(1280, 900)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """A folder of runs: a tiny MuJoCo run (oracle and reference on obstacles/1), and a run whose
    config.json holds secrets, and a file outside the runs that a symbolic link points at."""
    from quarc.eval.runner import EvalConfig, run_eval

    base = tmp_path_factory.mktemp("web")
    root = base / "runs"
    cfg = EvalConfig(tasks="quarc", planners=["oracle", "reference"], task_ids=["obstacles/1"], sim=SIM,
                     image_size=(480, 270), out=str(root / "tiny"), progress=False, cache="off")
    run_eval(cfg, log=lambda m: None)
    (base / "secret.txt").write_text("TOP-SECRET-OUTSIDE")
    (root / "tiny" / "leak.txt").symlink_to(base / "secret.txt")
    (root / "tiny" / "images" / "leak.png").symlink_to(base / "secret.txt")
    (root / "tiny" / "videos").mkdir()
    (root / "tiny" / "videos" / "clip.mp4").write_bytes(bytes(range(256)) * 64)  # served in ranges, as a player asks
    sec = root / "interrupted"
    sec.mkdir()
    rec = json.loads((root / "tiny" / "config.json").read_text())
    rec["config"]["model_options"] = {"api_key": "sk-in-config-0123456789abcdef", "timeout": 5}
    rec["config"]["base_url"] = "https://alice:pa55word@llm.example.com/v1"
    (sec / "config.json").write_text(json.dumps(rec))
    (sec / "results.jsonl").write_text("")
    return root


server = server_fixture()


def _images_loaded(page) -> tuple[int, int]:
    page.wait_for_load_state("load")
    return page.evaluate("() => { const im = [...document.images]; "
                         "return [im.length, im.filter(i => i.complete && i.naturalWidth > 0).length]; }")


# --- runs and episodes ----------------------------------------------------------------------
def test_run_list_run_and_episode_pages_show_what_the_report_shows(page, server, tmp_path):
    page.goto(server.url)
    row = page.locator('#run-list tr[data-run="tiny"]')
    assert "finished" in row.inner_text() and "2/2" in row.inner_text()
    assert page.locator('#run-list tr[data-run="interrupted"]').count() == 1
    row.locator("a").click()
    page.wait_for_url("**/runs/tiny/")
    table = page.inner_text("#results-table")
    assert "Collision Avoidance" in table and "100.0%" in table
    total, loaded = _images_loaded(page)
    assert total == loaded == 1  # the success plot (model-free planners: no model-calls plot)
    page.click('#episodes tr[data-episode="reference__obstacles__1__0"] a')
    page.wait_for_url("**/episodes/reference__obstacles__1__0.html")
    assert "Verdict:" in page.inner_text("#verdict") and "success" in page.inner_text("#verdict")
    assert page.locator("h3", has_text="Step ").count() == 9
    text = page.inner_text("main")
    assert "effect:" in text and "Reference answer:" in text and "move_to_white_bowl" in text
    total, loaded = _images_loaded(page)
    if SIM == "mujoco":  # the stepper: the image before each step and the final state; the first shown
        assert total == 10 and loaded >= 1
    else:
        assert total == loaded == 0
    screenshot(page, tmp_path, "t-episode")
    page.click("text=all episodes")  # the report's own link goes back to the run
    page.wait_for_url("**/runs/tiny/")


def test_compare_marks_the_first_divergence(page, server, tmp_path):
    page.goto(server.url + "compare")
    page.select_option('select[name="a"]', "tiny")
    page.select_option('select[name="pa"]', "oracle")
    page.select_option('select[name="b"]', "tiny")
    page.select_option('select[name="pb"]', "reference")
    page.click('#pick button[type="submit"]')
    page.wait_for_selector("#tasks")
    task = page.locator('#tasks tr.task[data-task="obstacles/1"]')
    assert task.get_attribute("data-divergence") == "8"
    assert "step 8" in task.locator("td.divergence").inner_text()
    div = task.locator("tr.diverge")
    assert div.count() == 1 and div.get_attribute("data-step") == "8"
    cells = div.locator("td").all_inner_texts()
    assert cells[1:3] == ["DONE", "put_spoon_back"] and "first divergence" in cells[3]
    assert task.locator("tr.same").count() == 7 and task.locator("tr.after").count() == 1
    assert "both succeeded 1" in page.inner_text("#tally")
    sides = page.locator(".side table")
    assert sides.count() == 2 and all("100.0%" in t for t in sides.all_inner_texts())
    screenshot(page, tmp_path, "t-compare")


# --- live -----------------------------------------------------------------------------------
def test_episodes_and_steps_appear_live_while_eval_writes_the_run(browser, server, runs, tmp_path):
    from quarc.eval.runner import EvalConfig, run_eval
    from quarc.planners import register, registry

    gate = threading.Semaphore(0)
    register("gated", lambda **kw: GatedPlanner(gate), "test planner")
    cfg = EvalConfig(tasks="quarc", planners=["gated"], task_ids=["obstacles/1", "distance/1"], sim="symbolic",
                     image_size=None, out=str(runs / "sweep"), progress=False, cache="off")
    worker = threading.Thread(target=run_eval, args=(cfg,), kwargs={"log": lambda m: None}, daemon=True)
    ctx = browser.new_context(viewport={"width": 1280, "height": 720})
    try:
        worker.start()
        run_page, ep_page = ctx.new_page(), ctx.new_page()
        for _ in range(100):  # until the run's config.json is there
            if run_page.goto(server.url + "runs/sweep/").status == 200:
                break
            time.sleep(0.1)
        run_page.evaluate("() => { window.__same_page = 'yes'; }")
        assert run_page.get_attribute("#progress", "data-status") == "running"
        for _ in range(3):
            gate.release()
        first = run_page.locator("#running tr[data-episode]")
        run_page.wait_for_function("() => { const c = document.querySelector('#running td.nsteps'); return c && c.textContent === '3'; }",
                                   timeout=15000)
        fid = first.first.get_attribute("data-episode")
        from quarc.suites import load_tasks

        answer = load_tasks("quarc").get(first.first.locator("td a").inner_text()).answer
        assert first.first.locator("td.latest").inner_text() == answer[2]
        screenshot(run_page, tmp_path, "live")
        list_page = ctx.new_page()
        list_page.goto(server.url)
        assert "running" in list_page.inner_text('#run-list tr[data-run="sweep"]')
        screenshot(list_page, tmp_path, "runs")
        ep_page.goto(server.url + f"runs/sweep/episodes/{fid}.html")
        assert ep_page.get_attribute("#now", "data-steps") == "3"
        assert "Reference answer" not in ep_page.inner_text("main")  # not while it runs
        ep_page.evaluate("() => { window.__same_page = 'yes'; }")
        gate.release()
        ep_page.wait_for_selector('#now[data-steps="4"]', timeout=15000)
        for _ in range(5):  # the rest of the first episode (9 steps with DONE)
            gate.release()
        run_page.wait_for_function("() => document.querySelector('#progress').dataset.done === '1'", timeout=15000)
        ep_page.wait_for_selector("#verdict", timeout=15000)
        assert "success" in ep_page.inner_text("#verdict")
        eta = run_page.inner_text("#eta")
        assert re.fullmatch(r"\d+m\d\ds", eta), eta
        # the list of finished episodes is a part of its own, refreshed by its own poll
        run_page.wait_for_function("() => document.querySelectorAll('#episodes tr[data-episode]').length === 1",
                                   timeout=15000)
        for _ in range(9):
            gate.release()
        worker.join(timeout=60)
        assert not worker.is_alive()
        run_page.wait_for_function("() => document.querySelector('#progress').dataset.status === 'finished'", timeout=15000)
        run_page.wait_for_selector("#live[data-settled='1']", timeout=15000)  # it stops polling
        run_page.wait_for_selector("#finished[data-settled='1']", timeout=15000)
        assert run_page.locator('#episodes tr[data-episode]').count() == 2
        assert run_page.evaluate("() => window.__same_page") == "yes" == ep_page.evaluate("() => window.__same_page")
    finally:
        for _ in range(30):
            gate.release()
        worker.join(timeout=60)
        registry.PLANNERS.unregister("gated")
        ctx.close()
    assert not (runs / "sweep" / "live").exists()  # the live files are gone with the run


# --- play -----------------------------------------------------------------------------------
def _click(page, skill: str, camera: bool = False) -> None:
    """Choose ``skill`` as a person would, and wait for the next turn (or the verdict)."""
    page.wait_for_selector(f'#choices button[data-skill="{skill}"]', timeout=60000)
    turn = page.get_attribute("#turn", "data-turn")
    with page.expect_navigation(timeout=60000):
        page.click(f'#choices button[data-skill="{skill}"]')
    page.wait_for_function("(old) => { const t = document.querySelector('#turn'); "
                           "return (t && t.dataset.turn !== old) || document.querySelector('#verdict'); }",
                           arg=turn, timeout=60000)
    if camera and page.locator("#turn").count():
        page.wait_for_function("() => { const i = document.querySelector('#camera'); "
                               "return i && i.complete && i.naturalWidth > 0; }", timeout=30000)


def _replay(tmp_path, task: str, plan, sim: str, in_process: bool = False) -> dict:
    """What ``quarc replay`` writes for ``plan`` (in this process: the same two functions it calls)."""
    if in_process:
        from quarc.eval.replay import replay, result_row
        from quarc.suites import load_tasks

        opts = {"physics": "fast"} if sim == "mujoco" else {}
        return result_row(*replay(load_tasks("quarc").get(task), plan, sim=sim, **opts))
    plans = tmp_path / "plans.jsonl"
    plans.write_text(json.dumps({"task": task, "plan": plan}) + "\n")
    p = quarc("replay", "--tasks", "quarc", "--plans", plans, "--sim", sim, "--json", "-")
    assert p.returncode == 0, p.stderr
    return json.loads(p.stdout.splitlines()[0])


def _same_verdict(row: dict, replayed: dict) -> None:
    for k in ("task", "category", "success", "steps", "reference_steps", "reasons", "plan"):
        assert row[k] == replayed[k], k


def test_a_person_plays_a_task_to_success_and_it_matches_replay(page, tmp_path):
    from quarc.suites import load_tasks

    answer = list(load_tasks("quarc").get("obstacles/1").answer)
    out = tmp_path / "play"
    game = Quarc("play", "--tasks", "quarc", "--task", "obstacles/1", "--sim", SIM, "--image-size", "640x360",
                 "--port", "0", "--out", out)
    try:
        assert game.url.endswith("/play")
        page.goto(game.url)
        page.wait_for_selector("#turn", timeout=60000)
        assert page.inner_text("#instruction") == load_tasks("quarc").get("obstacles/1").instruction
        assert "white bowl (with tofu pudding)" in page.inner_text("#objects")
        assert "Instruction:" in page.text_content("#prompt")  # in a closed <details>
        _click(page, "grasp_spoon", camera=SIM == "mujoco")  # blocked by the white bowl: not executed, feedback shown
        assert page.get_attribute("#turn", "data-step") == "1"
        fb = page.locator("#feedback p.fail")
        assert fb.get_attribute("data-predicate") == "obstacle_blocked_holder"
        assert "Cannot do grasp_spoon because the white bowl stands in the way" in fb.inner_text()
        if SIM == "mujoco":
            total, loaded = _images_loaded(page)
            assert total == loaded == 1
        screenshot(page, tmp_path, "t-play")
        seen = set()
        for skill in answer:
            if SIM == "mujoco":
                seen.add(page.get_attribute("#camera", "src"))
            _click(page, skill, camera=SIM == "mujoco")
        if SIM == "mujoco":
            assert len(seen) == len(answer) and all(f"step_{i:02d}.png" in " ".join(seen) for i in range(1, 10))
        page.wait_for_selector("#verdict", timeout=60000)
        assert page.get_attribute("#verdict", "data-success") == "true"
        assert page.inner_text("#plan").split() == answer
        game.wait_for(r"the run is finished", 60)
    finally:
        rc = game.stop()
    assert rc == 0
    rows = [json.loads(x) for x in (out / "results.jsonl").read_text().splitlines()]
    assert len(rows) == 1 and rows[0]["planner"] == "human" and rows[0]["success"]
    _same_verdict(rows[0], _replay(tmp_path, "obstacles/1", rows[0]["plan"], SIM, in_process=True))
    trace = json.loads((out / rows[0]["trace"]).read_text())
    assert [a["feasible"] for a in trace["steps"][0]["trace"]["affordance"]] == [False, True]


def test_a_person_fails_a_task_in_a_human_baseline_run_and_it_matches_replay(page, tmp_path):
    out = tmp_path / "human"
    refused = quarc("eval", "--planner", "human", "--tasks", "quarc", "--task", "distance/1", "--sim", "symbolic",
                    "--out", out)
    assert refused.returncode == 2 and "--serve" in refused.stderr and not out.exists()
    run = Quarc("eval", "--planner", "human", "--serve", "--port", "0", "--tasks", "quarc", "--task", "distance/1",
                "--sim", "symbolic", "--out", out, "--cache", "off")
    wrong = ["grasp_spoon", "move_to_grey_bowl", "scoop", "move_to_white_bowl", "scoop", "move_to_green_bowl",
             "drop_food", "DONE"]  # the grey bowl is out of reach: scooping there is refused
    try:
        page.goto(run.url)
        for skill in wrong:
            _click(page, skill)
            if skill == "scoop" and page.locator("#feedback").count():
                assert "Cannot do scoop" in page.inner_text("#feedback")
        page.wait_for_selector("#verdict", timeout=60000)
        assert page.get_attribute("#verdict", "data-success") == "false"
        reasons = page.inner_text("#reasons")
        # a choice posted from another site is refused
        conn = http.client.HTTPConnection(*run.origin[len("http://"):].split(":"))
        conn.request("POST", "/play/choose", body="turn=1&skill=DONE&csrf=x",
                     headers={"Origin": "http://evil.example", "Content-Type": "application/x-www-form-urlencoded"})
        assert conn.getresponse().status == 403
        page.goto(run.origin + "/runs/human/")
        assert "human" in page.inner_text("#episodes") and "failure" in page.inner_text("#episodes")
        run.wait_for(r"the run is finished", 60)
    finally:
        rc = run.stop()
    assert rc == 0, "".join(run.err)[-3000:]
    rows = [json.loads(x) for x in (out / "results.jsonl").read_text().splitlines()]
    assert len(rows) == 1 and rows[0]["planner"] == "human" and not rows[0]["success"]
    assert rows[0]["plan"] == wrong[:2] + wrong[3:]  # the refused scoop was not executed
    assert all(r in reasons for r in rows[0]["reasons"])
    _same_verdict(rows[0], _replay(tmp_path, "distance/1", rows[0]["plan"], "symbolic"))
    # the baseline run resumes like any other: nothing left to play
    again = Quarc("eval", "--planner", "human", "--serve", "--port", "0", "--tasks", "quarc", "--task", "distance/1",
                  "--sim", "symbolic", "--out", out, "--resume")
    try:
        again.wait_for(r"the run is finished", 60)
    finally:
        again.stop()
    assert len((out / "results.jsonl").read_text().splitlines()) == 1
    report = quarc("report", out)
    assert report.returncode == 0, report.stderr
    page_html = next((out / "episodes").glob("human__*.html")).read_text()
    assert "Cannot do scoop" in page_html and "failure" in page_html


def test_eval_serve_prints_the_url_of_the_run_it_writes(page, tmp_path):
    out = tmp_path / "oracle-run"
    run = Quarc("eval", "--serve", "--port", "0", "--planner", "oracle", "--tasks", "quarc", "--task", "obstacles/1",
                "--task", "distance/1", "--sim", "symbolic", "--out", out)
    try:
        assert run.url.endswith("/runs/oracle-run/")
        run.wait_for(r"the run is finished", 120)
        page.goto(run.url)
        assert page.get_attribute("#progress", "data-status") == "finished"
        assert page.locator("#episodes tr[data-episode]").count() == 2
    finally:
        rc = run.stop()
    assert rc == 0


# --- safety ---------------------------------------------------------------------------------
def _get(server, path: str, headers=None, raw: bool = False):
    host, port = server.origin[len("http://"):].split(":")
    conn = http.client.HTTPConnection(host, int(port), timeout=30)
    conn.request("GET", path, headers=headers or {})  # the path goes as written: no client normalises it
    r = conn.getresponse()
    body = r.read()
    return (r.status, body, dict(r.getheaders())) if raw else (r.status, body.decode("utf-8", "replace"))


def test_path_traversal_secrets_and_foreign_hosts_are_refused(server, runs):
    before = tree(runs / "tiny")
    status, _ = _get(server, "/runs/tiny/images/reference__obstacles__1__0/step_01.png")
    assert status == (200 if SIM == "mujoco" else 404)
    status, body, headers = _get(server, "/runs/tiny/videos/clip.mp4", headers={"Range": "bytes=256-511"}, raw=True)
    assert status == 206 and body == bytes(range(256)) and headers["content-type"] == "video/mp4"
    for path in ["/runs/tiny/../../secret.txt", "/runs/tiny/%2e%2e/%2e%2e/secret.txt", "/runs/tiny/..%2f..%2fsecret.txt",
                 "/runs/tiny/%2E%2E%2F%2E%2E%2Fsecret.txt", "/runs/tiny//etc/passwd", "/runs/tiny/%2Fetc%2Fpasswd",
                 "/runs/tiny/leak.txt", "/runs/tiny/images/leak.png", "/runs/../secret.txt", "/runs/%2e%2e/secret.txt",
                 "/static/..%2fapp.py", "/static/%2e%2e/app.py", "/runs/tiny/report.html/../../../secret.txt",
                 "/runs/tiny/episodes/..%2f..%2f..%2fsecret.txt.html", "/runs/tiny/.%2e/.%2e/secret.txt"]:
        status, body = _get(server, path)
        assert status in (307, 404), (path, status)
        assert "TOP-SECRET" not in body and "root:" not in body, path
    pages = [_get(server, p)[1] for p in ("/", "/runs/interrupted/", "/runs/interrupted/config.json", "/runs/tiny/", "/compare",
                                           "/runs/tiny/episodes/oracle__obstacles__1__0.html", "/runs/tiny/config.json")]
    for body in pages:
        for secret in (FAKE_KEY, "sk-in-config-0123456789abcdef", "pa55word"):
            assert secret not in body
    assert "llm.example.com" in pages[1]  # the URL is shown, without its password
    status, _ = _get(server, "/", headers={"Host": "evil.example:80"})
    assert status == 400  # a page of another site whose name resolves here cannot read the runs
    assert tree(runs / "tiny") == before  # serving never writes into a run


def test_a_non_loopback_address_needs_allow_remote(tmp_path):
    for args in (["serve", tmp_path, "--host", "0.0.0.0"],
                 ["play", "--task", "obstacles/1", "--sim", "symbolic", "--host", "0.0.0.0", "--out", tmp_path / "p"],
                 ["eval", "--serve", "--planner", "oracle", "--sim", "symbolic", "--host", "192.168.1.5",
                  "--out", tmp_path / "e"]):
        p = quarc(*args, timeout=120)
        assert p.returncode == 2, p.stderr
        lines = p.stderr.strip().splitlines()
        assert len(lines) == 1 and "--allow-remote" in lines[0] and "not a loopback address" in lines[0], p.stderr
    assert not (tmp_path / "p").exists() and not (tmp_path / "e").exists()
