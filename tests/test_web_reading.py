"""Reading a run in the web app (issue 28), in Debian's chromium through Playwright: every table of
the report, an honest compare, the episode stepper, marks, pages in words, error pages, plots that
appear when a live run ends, and playing from ``quarc serve``'s index."""

import http.client
import json
import shutil
import threading
import time

import pytest

from web_helpers import GatedPlanner, browser_fixtures, sim_available, Quarc, screenshot, require_browser, server_fixture

pytestmark = require_browser()


SIM = "mujoco" if sim_available() else "symbolic"
browser, page = browser_fixtures(1440, 900)


def _run(out, **kw):
    from quarc.eval.runner import EvalConfig, run_eval

    opts = {"tasks": "quarc", "sim": "symbolic", "image_size": None, "progress": False, "cache": "off", **kw}
    return run_eval(EvalConfig(out=str(out), **opts), log=lambda m: None)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """tiny (oracle and reference, images), faulted (every scoop comes up empty), variants
    (2 paraphrases), plus (quarc-plus, constraints), killed (a model run killed before its first
    row), marked (faulted's rows carrying ``unsolvable_from``)."""
    root = tmp_path_factory.mktemp("read") / "runs"
    _run(root / "tiny", planners=["oracle", "reference"], task_ids=["obstacles/1"], sim=SIM, image_size=(480, 270))
    _run(root / "faulted", planners=["reference"], task_ids=["obstacles/1", "distance/1"],
         faults={"scoop-empty": 1.0})
    _run(root / "variants", planners=["oracle"], task_ids=["distance/1"], paraphrases=2)
    _run(root / "plus", tasks="quarc-plus", planners=["oracle"], limit=1)
    killed = root / "killed"
    killed.mkdir()
    rec = json.loads((root / "tiny" / "config.json").read_text())
    rec["config"].update(planners=["cot-sc-sa"], model="gpt-4o-mini")
    (killed / "config.json").write_text(json.dumps(rec))
    (killed / "results.jsonl").write_text("")
    _many(root / "tiny", root / "many")
    shutil.copytree(root / "faulted", root / "marked")
    global UNSOLVABLE_FIELD
    UNSOLVABLE_FIELD = _rows_take_unsolvable_from((root / "faulted" / "results.jsonl").read_text().splitlines()[0])
    if UNSOLVABLE_FIELD:
        rows = [json.loads(x) for x in (root / "marked" / "results.jsonl").read_text().splitlines()]
        (root / "marked" / "results.jsonl").write_text("".join(json.dumps(dict(r, unsolvable_from=UNSOLVABLE)) + "\n"
                                                               for r in rows))
    return root


def _many(src, dst, seeds: int = 120):
    """A copy of ``src`` whose every row is there for ``seeds`` seeds: more episodes than a page holds."""
    shutil.copytree(src, dst)
    rows = [json.loads(x) for x in (src / "results.jsonl").read_text().splitlines()]
    (dst / "results.jsonl").write_text("".join(json.dumps(dict(r, seed=s)) + "\n" for r in rows for s in range(seeds)))
    rec = json.loads((src / "config.json").read_text())
    rec.update(episodes=len(rows) * seeds)
    (dst / "config.json").write_text(json.dumps(rec))


def _rows_take_unsolvable_from(line: str) -> bool:
    """Whether result rows may carry ``unsolvable_from`` yet (the point-of-no-return work adds it)."""
    from quarc.eval.rows import parse_row

    try:
        parse_row(json.dumps(dict(json.loads(line), unsolvable_from=UNSOLVABLE)), "eval")
    except ValueError:
        return False
    return True


UNSOLVABLE_FIELD = False
UNSOLVABLE = {"step": 2, "skill": "scoop", "bowl": "white"}  # as the point-of-no-return check records it


server = server_fixture()


# --- defect 1: every table of the report; the static report itself -------------------------
def test_the_run_page_has_every_table_of_the_report_and_report_html_is_the_static_file(page, server, runs):
    page.goto(server.url + "runs/faulted/")
    assert "Recovery rate under injected faults" in page.inner_text("main")
    summary = json.loads((runs / "faulted" / "summary.json").read_text())
    rec = summary["recovery"]["reference"]["Average"]
    assert f"({rec['success']}/{rec['episodes']})" in page.locator("#recovery-table tr", has_text="Average").inner_text()
    planners = page.locator('#planners-table tr[data-planner="reference"]').all_inner_texts()[0].split("\t")
    assert planners[:3] == ["reference", "-", f"{summary['planners']['reference']['success']}/2"]
    page.goto(server.url + "runs/variants/")
    assert "mean / worst-of-2" in page.inner_text("main")
    assert "100.0 / 100.0 (1)" in page.inner_text("#variants-table")
    page.goto(server.url + "runs/plus/")
    assert page.locator("#constraints-table").count() == 1 and "All tagged" in page.inner_text("#constraints-table")
    r = page.goto(server.url + "runs/faulted/report.html")
    assert r.status == 200 and page.url.endswith("/runs/faulted/report.html")  # not sent to the app page
    assert page.title() == "faulted · quarc" and "QuARC evaluation" in page.inner_text("header")
    assert page.locator("#recovery-table").count() == 1


# --- defects 2, 3: compare offers only the run's planners, says what is missing, says why ----
def test_compare_offers_only_the_chosen_runs_planners_and_says_when_one_is_missing(page, server):
    page.goto(server.url + "compare?a=faulted&pa=oracle&b=tiny&pb=oracle")
    assert "the run faulted has no planner oracle" in page.inner_text("#missing")
    assert page.locator("#tasks").count() == 0  # no silent swap to another planner
    assert page.locator('select[name="pa"] option').all_inner_texts() == ["reference"]
    page.select_option('select[name="a"]', "tiny")
    assert page.locator('select[name="pa"] option').all_inner_texts() == ["oracle", "reference"]
    page.select_option('select[name="b"]', "faulted")
    assert page.locator('select[name="pb"] option').all_inner_texts() == ["reference"]


def test_compare_of_large_runs_is_paged(page, server):
    from quarc.apps.web.app import COMPARE_PAGE_SIZE as SIZE

    pages = -(-120 // SIZE)
    assert pages >= 2
    page.goto(server.url + "compare?a=many&pa=oracle&b=many&pb=reference")
    assert page.inner_text("#tally").startswith("120 episodes in both")  # the tally counts every pair
    first = page.locator("#tasks tr.task").evaluate_all("rs => rs.map(r => r.dataset.seed)")
    assert len(first) == SIZE and f"page 1 of {pages}" in page.inner_text("#pager")
    page.click('#pager a[rel="next"]')
    page.wait_for_url("**page=2**")
    second = page.locator("#tasks tr.task").evaluate_all("rs => rs.map(r => r.dataset.seed)")
    assert len(second) == min(SIZE, 120 - SIZE) and not set(second) & set(first)
    assert "A: many · oracle" in page.inner_text(".side") and f"page 2 of {pages}" in page.inner_text("#pager")
    page.click('#pager a[rel="prev"]')
    page.wait_for_url("**page=1**")
    assert page.locator("#tasks tr.task").evaluate_all("rs => rs.map(r => r.dataset.seed)") == first


def test_compare_shows_the_reasons_the_faults_and_where_it_became_unsolvable(page, server, runs, tmp_path):
    page.goto(server.url + "compare?a=tiny&pa=reference&b=marked&pb=reference")
    task = page.locator('#tasks tr.task[data-task="obstacles/1"]')
    row = next(r for r in map(json.loads, (runs / "marked" / "results.jsonl").read_text().splitlines())
               if r["task"] == "obstacles/1")
    b = task.locator("td.side-b")
    assert "failure" in b.inner_text() and row["reasons"] and all(x in b.inner_text() for x in row["reasons"])
    assert b.locator('.fault[data-fault="scoop-empty"]').count() >= 1
    if UNSOLVABLE_FIELD:
        assert "unsolvable after step 2: scoop at the white bowl" in b.inner_text()
    assert "success" in task.locator("td.side-a").inner_text()
    assert page.locator('h2 .mark[data-mark="faults"]').count() == 1  # B's header says faults were on
    screenshot(page, tmp_path, "t-compare")


# --- defect 4: a live run's plots without a reload; the end of a human run -----------------
def test_a_live_run_that_ends_shows_its_plots_without_a_reload(browser, server, runs):
    from quarc.eval.runner import EvalConfig, run_eval
    from quarc.planners import register, registry

    gate = threading.Semaphore(0)
    register("gated-read", lambda **kw: GatedPlanner(gate, "gated-read"), "test planner")
    cfg = EvalConfig(tasks="quarc", planners=["gated-read"], task_ids=["distance/1"], sim="symbolic", image_size=None,
                     out=str(runs / "ending"), progress=False, cache="off")
    worker = threading.Thread(target=run_eval, args=(cfg,), kwargs={"log": lambda m: None}, daemon=True)
    ctx = browser.new_context(viewport={"width": 1440, "height": 900})
    try:
        worker.start()
        pg = ctx.new_page()
        for _ in range(100):
            if pg.goto(server.url + "runs/ending/").status == 200:
                break
            time.sleep(0.1)
        assert pg.get_attribute("#progress", "data-status") == "running"
        pg.evaluate("() => { window.__same_page = 'yes'; }")
        for _ in range(30):
            gate.release()
        worker.join(timeout=60)
        pg.wait_for_selector("#finished .plots img", timeout=20000)
        pg.wait_for_selector("#finished[data-settled='1']", timeout=20000)
        assert pg.evaluate("() => window.__same_page") == "yes"
    finally:
        for _ in range(30):
            gate.release()
        worker.join(timeout=60)
        registry.PLANNERS.unregister("gated-read")
        ctx.close()


def _done(page):
    page.wait_for_selector('#choices button[data-skill="DONE"]', timeout=60000)
    with page.expect_navigation(timeout=60000):
        page.click('#choices button[data-skill="DONE"]')


def test_the_last_episode_of_a_human_run_says_the_run_is_finished(page, tmp_path):
    game = Quarc("play", "--tasks", "quarc", "--task", "distance/1", "--sim", "symbolic", "--port", "0",
                 "--out", tmp_path / "play")
    try:
        page.goto(game.url)
        _done(page)
        page.evaluate("() => { window.__same_page = 'yes'; }")  # a reload would lose it
        page.wait_for_selector("#verdict", timeout=60000)
        page.wait_for_function("() => document.querySelector('#next').textContent.includes('The run is finished')",
                               timeout=20000)
        assert page.evaluate("() => window.__same_page") == "yes"
        assert "next episode" not in page.inner_text("#play")
        page.click("#next a")  # the run's results
        page.wait_for_url("**/runs/play/")
        assert page.locator("#episodes tr[data-episode]").count() == 1
    finally:
        game.stop()


# --- defect 5 and pages in words -------------------------------------------------------------
def test_a_run_killed_before_its_first_row_names_its_model_and_model_free_planners_show_a_dash(page, server, runs):
    page.goto(server.url)
    cells = page.locator('#run-list tr[data-run="killed"] td').all_inner_texts()
    assert cells[5] == "gpt-4o-mini"
    assert page.locator('#run-list tr[data-run="tiny"] td').all_inner_texts()[5] == "-"
    page.goto(server.url + "runs/killed/")
    assert "model gpt-4o-mini" in page.inner_text("#run-info")
    page.goto(server.url + "runs/tiny/episodes/oracle__obstacles__1__0.html")
    text = page.inner_text("main")
    assert "model: -" in text and "None" not in text
    objects = json.loads(next((runs / "tiny" / "traces").glob("oracle__*.json")).read_text())["objects"]
    assert page.locator("#objects li").all_inner_texts() == objects and len(objects) >= 2  # a list, not a line
    record = page.locator("details.planner-record").first
    assert record.count() == 1 and record.get_attribute("open") is None  # the planner's JSON is folded
    assert '"source"' not in page.inner_text(".stepper")


# --- the stepper -------------------------------------------------------------------------------
def test_the_episode_stepper_shows_one_frame_at_a_time(page, server, runs, tmp_path):
    page.goto(server.url + "runs/tiny/episodes/reference__obstacles__1__0.html")
    trace = json.loads(next((runs / "tiny" / "traces").glob("reference__*.json")).read_text())
    frames = len(trace["steps"]) + (1 if trace.get("final_image") else 0)
    visible = page.locator(".stepper [data-frame]:visible")
    assert visible.count() == 1 and page.get_attribute("#stepper", "data-current") == "1"
    first = trace["steps"][0]
    assert visible.locator(".skill").inner_text() == first["skill"]
    assert visible.locator(".effect").inner_text() == first["outcome"]["effect"]
    page.keyboard.press("ArrowRight")
    assert page.get_attribute("#stepper", "data-current") == "2"
    assert page.locator(".stepper [data-frame]:visible .skill").inner_text() == trace["steps"][1]["skill"]
    page.keyboard.press("ArrowLeft")
    assert page.get_attribute("#stepper", "data-current") == "1"
    page.fill("#step-slider", str(frames))
    assert page.get_attribute("#stepper", "data-current") == str(frames)
    page.click("#step-prev")
    assert page.get_attribute("#stepper", "data-current") == str(frames - 1)
    if SIM == "mujoco":
        link = page.locator(".stepper [data-frame]:visible figure a")
        href = link.get_attribute("href")
        assert href.endswith(f"step_{frames - 1:02d}.png")
        shot = page.context.new_page()
        shot.goto(server.origin + href)
        assert shot.evaluate("() => document.images[0].naturalWidth") == 480  # the image as recorded
        shot.close()
    page.fill("#step-slider", "1")
    screenshot(page, tmp_path, "t-episode")
    # a step's feedback and the fault that struck it are beside its frame
    page.goto(server.url + "runs/faulted/episodes/reference__distance__1__0.html")
    trace = json.loads((runs / "faulted" / "traces" / "reference__distance__1__0.json").read_text())
    hit = next(s for s in trace["steps"] if (s.get("outcome") or {}).get("failures"))
    page.fill("#step-slider", str(hit["index"]))
    frame = page.locator(".stepper [data-frame]:visible")
    assert frame.locator(".feedback-line").first.inner_text() == hit["outcome"]["failures"][0]["message"]
    struck = trace["injected"][0]
    page.fill("#step-slider", str(struck["step"]))
    assert struck["effect"] in frame.locator('.fault[data-fault="scoop-empty"]').inner_text()
    assert frame.locator(".effect").inner_text() == trace["steps"][struck["step"] - 1]["outcome"]["effect"]


# --- marks, error pages, the episode list ----------------------------------------------------
def test_runs_with_faults_and_variants_are_marked_in_the_index_and_the_run_header(page, server, tmp_path):
    page.goto(server.url)
    assert page.locator('#run-list tr[data-run="faulted"] .mark[data-mark="faults"]').inner_text() == \
        "faults scoop-empty 100%"
    assert page.locator('#run-list tr[data-run="variants"] .mark[data-mark="paraphrases"]').inner_text() == \
        "2 phrasings per task"
    assert page.locator('#run-list tr[data-run="tiny"] .mark').count() == 0
    page.goto(server.url + "runs/faulted/")
    assert page.locator('h1 .mark[data-mark="faults"]').count() == 1
    assert page.locator('#episodes .mark[data-mark="faults"]').count() >= 1  # the episodes a fault struck
    screenshot(page, tmp_path, "t-run")


def test_error_pages_have_the_site_header_and_a_way_back(page, server):
    r = page.goto(server.url + "runs/no-such-run/")
    assert r.status == 404 and page.locator("header a", has_text="runs").count() == 1
    assert "No such run" in page.inner_text("#error")
    r = page.goto(server.url + "runs/tiny/episodes/nope__x__0.html")
    assert r.status == 404 and "No such episode" in page.inner_text("#error")
    page.click("#back a >> nth=0")
    page.wait_for_url("**/runs/tiny/")
    assert page.locator("#episodes").count() == 1


def test_the_episode_list_is_in_the_tables_order_and_sorts_by_column(page, server):
    from quarc.eval.pages.views import CATEGORIES

    page.goto(server.url + "runs/faulted/")
    cats = [c for c in page.locator("#episodes tr[data-episode] td:nth-child(2)").all_inner_texts()]
    assert cats == sorted(cats, key=CATEGORIES.index)
    page.click('#episodes th[data-sort="task"] a')
    page.wait_for_url("**sort=task**")
    tasks = page.locator("#episodes tr[data-episode] td:nth-child(1)").all_inner_texts()
    assert tasks == sorted(tasks)
    page.click('#episodes th[data-sort="task"] a')
    page.wait_for_url("**desc=1**")
    assert page.locator("#episodes tr[data-episode] td:nth-child(1)").all_inner_texts() == sorted(tasks, reverse=True)


# --- play from the index -------------------------------------------------------------------
def test_play_is_started_from_the_index_with_faults_as_on_the_command_line(page, tmp_path):
    (tmp_path / "runs").mkdir()
    s = Quarc("serve", "runs", "--port", "0", cwd=tmp_path)
    try:
        page.goto(s.url)
        page.fill('#launch input[name="task"]', "distance/1")
        page.fill('#launch input[name="faults"]', "scoop-emty=1")
        with page.expect_navigation():
            page.click('#launch button[type="submit"]')
        assert "did you mean" in page.inner_text("#launch-error") and "scoop-empty" in page.inner_text("#launch-error")
        # a game started from another site is refused
        conn = http.client.HTTPConnection(*s.origin[len("http://"):].split(":"))
        conn.request("POST", "/play/start", body="tasks=quarc&task=distance/1&csrf=x",
                     headers={"Origin": "http://evil.example", "Content-Type": "application/x-www-form-urlencoded"})
        assert conn.getresponse().status == 403
        page.fill('#launch input[name="task"]', "distance/1")
        page.fill('#launch input[name="faults"]', "scoop-empty=1")
        with page.expect_navigation():
            page.click('#launch button[type="submit"]')
        page.wait_for_url("**/play")
        page.wait_for_selector("#turn", timeout=60000)
        assert "distance/1" in page.inner_text("h1")
        screenshot(page, tmp_path, "t-play")
        _done(page)
        page.wait_for_selector("#verdict", timeout=60000)
        page.wait_for_function("() => document.querySelector('#next').textContent.includes('The run is finished')",
                               timeout=20000)
    finally:
        s.stop()
    folder = tmp_path / "runs" / "play" / "distance__1-symbolic"
    rows = [json.loads(x) for x in (folder / "results.jsonl").read_text().splitlines()]
    assert len(rows) == 1 and rows[0]["planner"] == "human" and rows[0]["plan"] == ["DONE"]
    assert json.loads((folder / "config.json").read_text())["config"]["faults"] == {"scoop-empty": 1.0}
