"""The documentation site: built with ``mkdocs build --strict`` as ``make docs`` builds it, its
generated reference pages checked against the code, its checks shown to catch what they are
for, and its pages opened in a real browser (Debian's chromium, no network)."""

from __future__ import annotations

import argparse
import functools
import http.server
import json
import os
import re
import shutil
import subprocess
import sys
import threading
from html.parser import HTMLParser
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
pytest.importorskip("mkdocs", reason="the docs extra is not installed (make test installs it)")


def mkdocs_build(config: Path, site: Path) -> subprocess.CompletedProcess:
    # Never -q: mkdocs counts the warnings that --strict turns into a failure only when they are logged.
    env = dict(os.environ, NO_MKDOCS_2_WARNING="1")
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(ROOT), env.get("PYTHONPATH")]))
    return subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "--config-file", str(config),
                           "--site-dir", str(site)], capture_output=True, text=True, timeout=600, env=env)


@pytest.fixture(scope="module")
def site(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("site") / "site"
    p = mkdocs_build(ROOT / "mkdocs.yml", out)
    assert p.returncode == 0, p.stderr[-4000:]
    assert "WARNING" not in p.stderr, p.stderr[-4000:]
    return out


def test_the_site_builds_strict_with_every_page(site):
    for page in ("index.html", "getting-started.html", "evaluating.html", "reproducing.html", "benchmarks.html",
                 "planners.html", "robustness.html", "web.html", "scaling.html", "extending.html", "speed.html",
                 "PERFORMANCE.html", "WORLD.html", "reference/cli.html", "reference/formats.html",
                 "reference/api.html"):
        assert (site / page).is_file(), page


# ---- the generated pages follow the code --------------------------------------------------------

def _walk(parser: argparse.ArgumentParser, path: tuple[str, ...]):
    yield path, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from _walk(sub, path + (name,))


def test_the_cli_page_has_every_command_and_option_of_the_parsers(site):
    from quarc.apps.cli import build_parser

    html = (site / "reference" / "cli.html").read_text()
    commands = list(_walk(build_parser(), ("quarc",)))
    assert len(commands) > 25
    for path, parser in commands:
        heading = re.search(r"<h\d id=\"[^\"]*\"><code>" + re.escape(" ".join(path)) + r"</code>", html)
        assert heading, f"no section for {' '.join(path)}"
        section = html[heading.end():]
        nxt = re.search(r"<h\d id=", section)
        section = section[: nxt.start()] if nxt else section
        for action in parser._actions:
            for flag in action.option_strings:
                if flag not in ("-h", "--help"):
                    assert f"<code>{flag}</code>" in section, f"{' '.join(path)} {flag}"


def test_the_formats_page_is_the_json_schema_of_the_models(site):
    from quarc.eval.planfile import PlanLine
    from quarc.eval.rows import ResultRow
    from quarc.tasks.schema import SuiteDoc, V1Task

    sys.path.insert(0, str(ROOT / "docs" / "hooks"))
    try:
        import reference  # the hook, as mkdocs loads it
    finally:
        sys.path.pop(0)
    text = reference.formats_markdown()
    blocks = [json.loads(b) for b in re.findall(r"```json\n(.*?)\n```", text, re.S)]
    assert blocks == [m.model_json_schema(mode="validation") for m in (SuiteDoc, V1Task, PlanLine, ResultRow)]
    html = (site / "reference" / "formats.html").read_text()
    assert html.count("additionalProperties") >= 4  # the schemas are strict (extra="forbid"), and rendered


class _Resources(HTMLParser):
    """Every URL a page makes the browser load (scripts, styles, images, fonts, frames)."""

    def __init__(self):
        super().__init__()
        self.urls: list[str] = []

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag in ("script", "img", "iframe", "source", "audio", "video") and a.get("src"):
            self.urls.append(a["src"])
        if tag == "link" and a.get("href") and set((a.get("rel") or "").split()) & {"stylesheet", "preload", "icon",
                                                                                       "modulepreload", "preconnect"}:
            self.urls.append(a["href"])


def test_the_built_site_loads_nothing_from_the_network(site):
    remote = re.compile(r"^(https?:)?//", re.I)
    for page in site.rglob("*.html"):
        p = _Resources()
        p.feed(page.read_text())
        assert p.urls, page
        assert not [u for u in p.urls if remote.match(u)], page
    for css in site.rglob("*.css"):
        assert not re.search(r"@import\s+url\(\s*['\"]?(https?:)?//|fonts\.googleapis", css.read_text()), css


def test_readme_links_into_the_docs_resolve():
    text = (ROOT / "README.md").read_text()
    links = re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", text)
    local = [l for l in links if not re.match(r"^[a-z]+:", l)]
    assert any(l.startswith("docs/") for l in local)
    for link in local:
        assert (ROOT / link).exists(), link
    assert len(text.splitlines()) <= 160


# ---- the strict build catches what it is for -----------------------------------------------------

def _broken_copy(tmp_path: Path, breakages: list[tuple[str, str]]) -> Path:
    shutil.copytree(ROOT / "docs", tmp_path / "docs")
    (tmp_path / "mkdocs.yml").write_text((ROOT / "mkdocs.yml").read_text().replace("paths: [.]", f"paths: [{ROOT}]"))
    for page, text in breakages:
        with open(tmp_path / "docs" / page, "a") as f:
            f.write(text)
    return tmp_path / "mkdocs.yml"


def test_the_strict_build_fails_on_a_broken_link_an_anchor_or_a_page_left_out_of_the_navigation(tmp_path):
    # One build for the three: --strict fails on any warning, and each breakage must give its own.
    config = _broken_copy(tmp_path, [("index.md", "\n[a link](no-such-page.md)\n"),
                                     ("planners.md", "\n[an anchor](benchmarks.md#no-such-section)\n"),
                                     ("orphan.md", "# A page the navigation does not list\n")])
    p = mkdocs_build(config, tmp_path / "site")
    assert p.returncode != 0
    warnings = [line for line in p.stderr.splitlines() if line.startswith("WARNING")]
    assert len(warnings) == 3, p.stderr[-3000:]
    for message in ("'no-such-page.md'", "'#no-such-section'", "not included in the \"nav\""):
        assert any(message in w for w in warnings), (message, warnings)
    assert "orphan.md" in p.stderr


def test_the_strict_build_fails_on_an_api_reference_to_a_name_that_no_longer_exists(tmp_path):
    config = _broken_copy(tmp_path, [("reference/api.md", "\n::: quarc.registry.NoSuchName\n")])
    p = mkdocs_build(config, tmp_path / "site")
    assert p.returncode != 0
    assert "quarc.registry.NoSuchName" in p.stderr, p.stderr[-3000:]


# ---- in a browser ---------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def served(site):
    handler = functools.partial(http.server.SimpleHTTPRequestHandler, directory=str(site))
    handler.log_message = lambda *a, **k: None
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{server.server_address[1]}"
    finally:
        server.shutdown()
        server.server_close()
        thread.join(timeout=5)


def test_pages_render_with_their_navigation_in_a_browser(served):
    from web_helpers import CHROMIUM, CHROMIUM_ARGS

    if CHROMIUM is None:
        pytest.skip("chromium is not installed (.ci/run installs it)")
    playwright = pytest.importorskip("playwright.sync_api")
    pages = {"index.html": "quarc", "reference/cli.html": "Command line reference",
             "getting-started.html": "Getting started"}
    with playwright.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        try:
            page = browser.new_page()
            errors, outside = [], []
            page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
            page.on("pageerror", lambda e: errors.append(str(e)))

            def route(r):
                if r.request.url.startswith(served):
                    r.continue_()
                else:
                    outside.append(r.request.url)
                    r.abort()

            page.route("**/*", route)
            for path, title in pages.items():
                response = page.goto(f"{served}/{path}", wait_until="networkidle")
                assert response.ok, path
                assert page.locator("article h1").first.inner_text().strip().rstrip("¶").strip() == title
                nav = page.locator("nav.md-nav--primary")
                assert nav.count() == 1
                labels = nav.locator("a.md-nav__link").all_inner_texts()
                for label in ("Getting started", "Command line", "Extending quarc", "Current figures"):
                    assert any(label in x for x in labels), (path, label, labels)
                assert page.locator("link[rel=stylesheet]").count() >= 1
                # the theme's stylesheet applied: the header is laid out as a bar, not as plain text
                assert page.locator("header.md-header").evaluate("e => getComputedStyle(e).position") in ("sticky", "fixed")
            page.goto(f"{served}/reference/cli.html", wait_until="networkidle")
            assert page.locator("table").count() > 20
            page.locator("a.md-nav__link", has_text="Evaluating a model").first.click()
            page.wait_for_load_state("networkidle")
            assert page.url.endswith("/evaluating.html")
            assert errors == [], errors
            assert outside == [], outside
        finally:
            browser.close()


def test_license_citation_and_changelog_agree_with_the_package():
    import tomllib

    import yaml

    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    cff = yaml.safe_load((ROOT / "CITATION.cff").read_text())
    assert cff["cff-version"] == "1.2.0" and cff["type"] == "software"
    assert cff["version"] == project["version"]
    assert cff["license"] == project["license"]["text"] == "MIT"
    assert "MIT License" in (ROOT / "LICENSE").read_text()
    paper = cff["preferred-citation"]
    assert paper["title"].startswith("Mitigating Cross-Modal Distraction") and len(paper["authors"]) == 5
    changelog = (ROOT / "CHANGELOG.md").read_text()
    assert f"## {project['version']}" in changelog
    for suite in ("quarc", "quarc-plus"):  # the suites' current versions are the ones the changelog names
        version = json.loads((ROOT / "quarc" / "tasks" / "data" / f"{suite}.json").read_text())["version"]
        assert re.search(rf"\| `{re.escape(suite)}` [^|]*\| \*\*{version}\*\* \|", changelog), (suite, version)
