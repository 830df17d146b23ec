"""Helpers of the web app's browser tests: the quarc command as a subprocess, the browser, screenshots."""

from __future__ import annotations

import os
import re
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
#: How this machine's chromium runs as root, headless, with no network of its own.
CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync"]
ROOT = Path(__file__).resolve().parent.parent
#: Set QUARC_SCREENSHOTS=docs/images to regenerate the screenshots the browser tests make for
#: docs/web.md (the runs list, a live run); docs/screenshots.py makes the run, episode, compare and play pages.
SHOTS = os.environ.get("QUARC_SCREENSHOTS")
FAKE_KEY = "sk-test-NEVER-SHOWN-0123456789abcdefghij"


def env() -> dict:
    e = dict(os.environ)
    e.setdefault("MUJOCO_GL", "egl")
    e["OPENAI_API_KEY"] = FAKE_KEY  # the app must never show it
    e["PYTHONUNBUFFERED"] = "1"
    return e


def quarc(*args, cwd=None, timeout=300) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "quarc", *map(str, args)], capture_output=True, text=True,
                          timeout=timeout, cwd=cwd, env=env())


class Quarc:
    """A quarc command that serves (serve, play, eval --serve), with the URL it prints."""

    def __init__(self, *args, cwd=None, wait: float = 120.0):
        self.proc = subprocess.Popen([sys.executable, "-m", "quarc", *map(str, args)], stdout=subprocess.PIPE,
                                     stderr=subprocess.PIPE, text=True, cwd=cwd, env=env())
        self.out: list[str] = []
        self.err: list[str] = []
        self._readers = [threading.Thread(target=self._read, args=(self.proc.stdout, self.out), daemon=True),
                         threading.Thread(target=self._read, args=(self.proc.stderr, self.err), daemon=True)]
        for t in self._readers:
            t.start()
        self.url = self.wait_for(r"(http://127\.0\.0\.1:\d+)(/\S*)", wait).group(0)
        self.origin = re.match(r"http://[^/]+", self.url).group(0)

    @staticmethod
    def _read(stream, into):
        for line in stream:
            into.append(line)

    def wait_for(self, pattern: str, timeout: float):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            for line in list(self.out):
                m = re.search(pattern, line)
                if m:
                    return m
            if self.proc.poll() is not None and not any(re.search(pattern, x) for x in self.out):
                time.sleep(0.2)
                raise AssertionError(f"quarc exited {self.proc.returncode}: {''.join(self.out)}{''.join(self.err)[-3000:]}")
            time.sleep(0.05)
        raise AssertionError(f"no {pattern!r} within {timeout} s: {''.join(self.out)}{''.join(self.err)[-3000:]}")

    def stop(self) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout=10)
        for t in self._readers:
            t.join(timeout=5)
        return self.proc.returncode


def screenshot(page, tmp_path: Path, name: str) -> Path:
    """A screenshot of ``page`` (that it is not blank is checked); with $QUARC_SCREENSHOTS also a small
    PNG ``web-<name>.png`` there, unless ``name`` starts with ``t-``."""
    from PIL import Image

    raw = tmp_path / f"{name}.png"
    page.screenshot(path=str(raw))
    img = Image.open(raw).convert("RGB")
    lo, hi = img.convert("L").getextrema()
    assert hi - lo > 100, f"the {name} screenshot is blank"
    if SHOTS and not name.startswith("t-"):  # t-: a test's own look at a page docs/screenshots.py shows
        folder = Path(SHOTS) if Path(SHOTS).is_absolute() else ROOT / SHOTS
        folder.mkdir(parents=True, exist_ok=True)
        out = folder / f"web-{name}.png"
        img.quantize(colors=128, method=Image.Quantize.MEDIANCUT).save(out, optimize=True)
        assert out.stat().st_size < 200_000, f"{out} is {out.stat().st_size} bytes"
    return raw


def tree(folder: Path) -> dict:
    """Every file under ``folder`` with its size and modification time (to see that nothing wrote there)."""
    return {str(p.relative_to(folder)): (p.stat().st_size, p.stat().st_mtime_ns)
            for p in sorted(folder.rglob("*")) if p.is_file()}


def sim_available() -> bool:
    """Whether the MuJoCo world can be loaded here (the sim extra): else the tests use the symbolic one."""
    try:
        import quarc.robot.world  # noqa: F401  (the sim extra, optional in a test run)
    except Exception:
        return False
    return True


def browser_fixtures(width: int, height: int):
    """The ``browser`` (one chromium per module) and ``page`` (a fresh context of ``width`` x
    ``height`` that fails the test on a JavaScript error) fixtures of a browser test module."""
    import pytest
    from playwright.sync_api import sync_playwright  # the test extra, imported by the modules that use it

    @pytest.fixture(scope="module")
    def browser():
        with sync_playwright() as p:
            b = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
            yield b
            b.close()

    @pytest.fixture
    def page(browser):
        ctx = browser.new_context(viewport={"width": width, "height": height})
        pg = ctx.new_page()
        errors = []
        pg.on("pageerror", lambda e: errors.append(str(e)))
        yield pg
        ctx.close()
        assert not errors, errors

    return browser, page


def require_browser():
    """What a browser test module needs (the web extra, Playwright, Debian's chromium): skips the
    module when a part is missing; returns its ``pytestmark`` (skipped without chromium)."""
    import pytest

    os.environ.setdefault("MUJOCO_GL", "egl")
    for module in ("starlette", "uvicorn", "jinja2"):  # the web extra
        pytest.importorskip(module)
    pytest.importorskip("playwright.sync_api")
    return pytest.mark.skipif(CHROMIUM is None, reason="chromium is not installed (.ci/run installs it)")


def server_fixture():
    """The ``server`` fixture of a browser test module: ``quarc serve runs`` on a free port, in
    the folder above the module's ``runs`` fixture (the runs it serves), stopped at the end."""
    import pytest

    @pytest.fixture(scope="module")
    def server(runs):
        s = Quarc("serve", "runs", "--port", "0", cwd=runs.parent)
        yield s
        assert s.stop() in (0, -15)

    return server


class GatedPlanner:
    """The reference answer, one step each time the test opens ``gate`` (a semaphore), so that a
    browser test sees a run while it is being written."""

    uses_image = False
    needs_model = False

    def __init__(self, gate, name: str = "gated"):
        from quarc.planners.scripted import ReferencePlanner  # the project, imported once the test runs

        self.name, self.gate, self.inner = name, gate, ReferencePlanner()

    def reset(self, task):
        self.inner.reset(task)

    def act(self, obs):
        self.gate.acquire(timeout=60)  # never hangs the run for good
        d = self.inner.act(obs)
        d.trace["source"] = self.name
        return d
