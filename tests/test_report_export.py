"""report.html is the static export of the web app's run page (issue 28, defect 1): one set of
autoescaped templates (quarc.eval.pages) renders both, so the static file shows every table the
app shows and escapes what the app escapes. In Debian's chromium through Playwright: the report
from disk (file://, no server), the app through ``quarc serve``."""

import copy
import os
import re
from pathlib import Path

import pytest
import yaml

from web_helpers import CHROMIUM, server_fixture

os.environ.setdefault("MUJOCO_GL", "egl")
ROOT = Path(__file__).resolve().parent.parent
browser_test = pytest.mark.skipif(CHROMIUM is None, reason="chromium is not installed (.ci/run installs it)")

#: A task number and an instruction with markup, an ampersand and both quotes.
HOSTILE_ID = """<script>document.body.dataset.pwned=1</script> & "q" 'x'"""
HOSTILE_INSTRUCTION = ("""Put a scoop of bubble <b>into</b> the bowl with tofu pudding & "more" 'here' """
                       """<script>document.body.dataset.pwned=2</script>""")


def test_no_html_is_built_from_strings_in_the_eval_layer():
    """The old report's string builder is gone: every page is a template of quarc/eval/pages."""
    built = [f"{p.relative_to(ROOT)}:{i}" for p in (ROOT / "quarc" / "eval").rglob("*.py")
             for i, line in enumerate(p.read_text("utf-8").splitlines(), 1) if re.search(r"<(table|tr|td|h2)\b", line)]
    assert not built, built


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """mixed (two planners, every scoop empty, 2 phrasings per task: recovery, variants, efficiency,
    unsolvable episodes) and hostile (a task whose id and instruction hold markup)."""
    from test_trust_tasks import V1_TASK

    from quarc.eval.runner import EvalConfig, run_eval

    root = tmp_path_factory.mktemp("export") / "runs"
    opts = {"sim": "symbolic", "image_size": None, "progress": False, "cache": "off"}
    run_eval(EvalConfig(tasks="quarc", planners=["oracle", "reference"], task_ids=["distance/1", "obstacles/1"],
                        faults={"scoop-empty": 1.0}, paraphrases=2, out=str(root / "mixed"), **opts), log=lambda m: None)
    task = dict(copy.deepcopy(V1_TASK), instruction=HOSTILE_INSTRUCTION)
    src = root.parent / "tasks.yaml"
    src.write_text(yaml.safe_dump({"general_easy": {HOSTILE_ID: task}}), "utf-8")
    run_eval(EvalConfig(tasks=str(src), planners=["oracle"], out=str(root / "hostile"), **opts), log=lambda m: None)
    return root


server = server_fixture()


@pytest.fixture(scope="module")
def browser():
    sync_api = pytest.importorskip("playwright.sync_api")
    if CHROMIUM is None:
        pytest.skip("chromium is not installed")
    from web_helpers import CHROMIUM_ARGS

    with sync_api.sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        yield b
        b.close()


@pytest.fixture
def page(browser):
    ctx = browser.new_context(viewport={"width": 1440, "height": 900})
    pg = ctx.new_page()
    errors, dialogs = [], []
    pg.on("pageerror", lambda e: errors.append(str(e)))
    pg.on("dialog", lambda d: (dialogs.append(d.message), d.dismiss()))
    yield pg
    ctx.close()
    assert not errors and not dialogs, (errors, dialogs)


def _sections(page) -> tuple[set, set]:
    """The titles (h2) and the table ids of the page's main part."""
    return (set(page.locator("h2").all_inner_texts()),
            set(page.evaluate("() => [...document.querySelectorAll('table[id]')].map(t => t.id)")))


@browser_test
def test_report_html_has_the_tables_of_the_run_page(page, server, runs):
    page.goto((runs / "mixed" / "report.html").as_uri())
    titles, tables = _sections(page)
    for t in ("Success rate (%)", "Recovery rate under injected faults (%)", "Robustness: 2 variants per task",
              "Planners", "Efficiency", "Episodes that became unsolvable", "Episodes", "Configuration"):
        assert t in titles, (t, titles)
    assert {"results-table", "recovery-table", "variants-table", "variants-tasks", "planners-table",
            "efficiency-table", "episodes"} <= tables
    planners = page.locator('#planners-table tr[data-planner="reference"] td').all_inner_texts()
    assert planners[:2] == ["reference", "-"] and len(planners) == 10  # model, calls, tokens, cost, replans, errors
    assert page.locator("#episodes tr[data-episode]").count() == 8  # all of them, one page
    assert page.evaluate("() => document.body.dataset.imagesLoaded") == "1"  # the plot, inlined
    page.goto(server.url + "runs/mixed/")
    assert _sections(page) == (titles, tables)
    # an episode page opened from the report: the stepper works offline, and the way back
    page.goto((runs / "mixed" / "report.html").as_uri())
    page.click('#episodes tr[data-episode] a >> nth=5')
    page.wait_for_load_state("load")
    assert page.locator(".stepper [data-frame]:visible").count() == 1
    page.keyboard.press("ArrowRight")
    assert page.get_attribute("#stepper", "data-current") == "2"
    assert page.locator('.fault[data-fault="scoop-empty"]').count() >= 1
    page.click("#back-to-run")
    page.wait_for_load_state("load")
    assert page.url.endswith("/mixed/report.html")


@browser_test
def test_markup_in_a_task_id_and_instruction_is_text_in_report_html_and_in_the_app(page, server, runs):
    task = f"general_easy/{HOSTILE_ID}"
    for where in ((runs / "hostile" / "report.html").as_uri(), server.url + "runs/hostile/"):
        page.goto(where)
        assert page.evaluate("() => document.body.dataset.pwned") is None
        assert page.locator("#episodes td:first-child a").all_inner_texts() == [task]
        page.click("#episodes td:first-child a")
        page.wait_for_load_state("load")
        assert page.locator("h1").inner_text().startswith(task)
        assert f"Instruction: {HOSTILE_INSTRUCTION}" in page.inner_text("body")
        assert page.locator("b", has_text="into").count() == 0 and page.locator("script").count() == 1
        assert page.evaluate("() => document.body.dataset.pwned") is None
    html = (runs / "hostile" / "report.html").read_text("utf-8")
    assert "<script>document" not in html and "<b>into" not in html
    assert len(re.findall(r"<script\b", html)) == 1  # the page's own, inlined
