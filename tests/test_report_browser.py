"""The HTML report, loaded in a real headless browser (Debian's chromium)."""

import re
import shutil
import subprocess

import pytest

from quarc.eval.runner import EvalConfig, run_eval
from quarc.planners import register
from quarc.planners.scripted import ScriptedPlanner

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
pytestmark = pytest.mark.skipif(CHROMIUM is None, reason="chromium is not installed (.ci/run installs it)")


class SkipThePull(ScriptedPlanner):
    """The reference answer without its pull: the typical mistake of the Collision category."""

    name = "skip-pull"

    def reset(self, task):
        a = list(task.answer)
        if "pull_bowl_closer" in a:
            i = a.index("pull_bowl_closer")
            a = a[: i - 1] + a[i + 1:]
        self.plan = a[:-1]
        super().reset(task)


def browse(url: str, tmp_path, screenshot=None) -> str:
    args = [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
            "--disable-background-networking", "--disable-component-update", "--disable-sync",
            f"--user-data-dir={tmp_path / 'profile'}", "--virtual-time-budget=10000", "--window-size=1280,2200"]
    if screenshot:
        args += [f"--screenshot={screenshot}"]
    else:
        args += ["--dump-dom"]
    p = subprocess.run(args + [url], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr[-2000:]
    return p.stdout


def _sim_available() -> bool:
    try:
        import quarc.robot.world  # noqa: F401
    except Exception:
        return False
    return True


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    register("skip-pull", SkipThePull, "test planner")
    sim = "mujoco" if _sim_available() else "symbolic"
    cfg = EvalConfig(tasks="quarc", planners=["oracle", "skip-pull"], categories=["obstacles"], limit=1,
                     sim=sim, image_size=(320, 180), out=str(out), progress=False, cache="off")
    try:
        run_eval(cfg, log=lambda m: None)
    finally:
        from quarc.planners import registry

        registry.PLANNERS.unregister("skip-pull")
    return out, sim


def test_index_shows_the_table_and_the_episodes(run, tmp_path):
    out, _ = run
    dom = browse((out / "report.html").as_uri(), tmp_path)
    assert "QuARC evaluation" in dom
    table = re.search(r'<table id="results-table">(.*?)</table>', dom, re.S).group(1)
    assert "Collision Avoidance" in table and "100.0%" in table and "0.0%" in table
    assert dom.count('<td><a href="episodes/') == 2  # the episode list's links (the unsolvable list has its own)
    assert 'data-images-loaded="1"' in dom  # the success plot (model-free planners: no model-calls plot)


def test_episode_page_shows_steps_images_and_reasons(run, tmp_path):
    out, sim = run
    page = next(p for p in (out / "episodes").glob("skip-pull__*.html"))
    dom = browse(page.as_uri(), tmp_path)
    assert "Verdict:" in dom and "failure" in dom
    reasons = re.search(r'<ul id="reasons">(.*?)</ul>', dom, re.S).group(1)
    assert "knocked over" in reasons
    assert dom.count("<h3>Step ") >= 5 and "executed although infeasible" in dom
    total = int(re.search(r'data-images-total="(\d+)"', dom).group(1))
    loaded = int(re.search(r'data-images-loaded="(\d+)"', dom).group(1))
    if sim == "mujoco":
        assert total >= 6 and loaded == total
    else:
        assert total == loaded


def test_screenshot_is_not_blank(run, tmp_path):
    out, _ = run
    shot = tmp_path / "shot.png"
    browse((out / "report.html").as_uri(), tmp_path, screenshot=str(shot))
    from PIL import Image

    img = Image.open(shot).convert("L")
    lo, hi = img.getextrema()
    assert hi - lo > 100  # text and plots on a white page


# --- hostile names (issue 27, class 3): in a real browser, through Playwright ---------------------------
HOSTILE = '"><img src=x onerror="document.body.dataset.pwned=1">'


@pytest.fixture(scope="module")
def chromium_page():
    sync_api = pytest.importorskip("playwright.sync_api")
    with sync_api.sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=["--no-sandbox", "--disable-gpu", "--no-first-run"])
        page = b.new_page()
        dialogs = []
        page.on("dialog", lambda d: (dialogs.append(d.message), d.dismiss()))
        yield page, dialogs
        b.close()


def test_a_hostile_task_id_is_text_in_the_report_and_its_link_opens_its_page(chromium_page, tmp_path):
    import copy

    import yaml

    from test_trust_tasks import V1_TASK

    page, dialogs = chromium_page
    src = tmp_path / "tasks.yaml"
    src.write_text(yaml.safe_dump({"general_easy": {HOSTILE: copy.deepcopy(V1_TASK), "x__1": copy.deepcopy(V1_TASK),
                                                    "x/1": copy.deepcopy(V1_TASK)}}), "utf-8")
    out = tmp_path / "run"
    run_eval(EvalConfig(tasks=str(src), planners=["oracle"], sim="symbolic", image_size=None, out=str(out),
                        progress=False, cache="off"), log=lambda m: None)
    page.goto((out / "report.html").as_uri())
    assert page.evaluate("() => document.body.dataset.pwned") is None and not dialogs
    assert page.evaluate("() => [...document.images].filter(i => i.getAttribute('src') === 'x').length") == 0
    cells = page.locator("#episodes td:first-child a")
    assert sorted(cells.all_inner_texts()) == sorted(f"general_easy/{i}" for i in (HOSTILE, "x__1", "x/1"))
    seen = set()
    for i in range(cells.count()):  # every link opens the page of its own task
        page.goto((out / "report.html").as_uri())
        link = page.locator("#episodes td:first-child a").nth(i)
        task = link.inner_text()
        link.click()
        page.wait_for_load_state("load")
        assert page.locator("h1").inner_text().startswith(task)
        assert page.evaluate("() => document.body.dataset.pwned") is None
        seen.add(page.url)
    assert len(seen) == 3 and not dialogs


def test_the_report_policy_stops_markup_that_escaping_would_have_missed(chromium_page, run, tmp_path):
    """A second line of defence: markup in a page (as if a name had slipped through unescaped) does
    not run, while the page's own script does."""
    page, dialogs = chromium_page
    out, _ = run
    html = (out / "report.html").read_text("utf-8")
    p = out / "tampered.html"  # beside report.html, so that its relative links (the plot's file) hold
    p.write_text(html.replace("<main>", '<main><img src=x onerror="document.body.dataset.pwned=1">'
                              "<script>alert(1)</script>", 1), "utf-8")
    try:
        page.goto(p.as_uri())
        page.wait_for_load_state("load")
        assert page.evaluate("() => document.body.dataset.pwned") is None and not dialogs
        assert page.evaluate("() => document.body.dataset.imagesTotal") == "2"  # its own script ran: the plot and x
    finally:
        p.unlink()
