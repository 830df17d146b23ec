"""The web app's screenshots on docs/web.md: the run, episode, compare and play pages at 1440x900.

    python docs/screenshots.py [--out docs/images] [--sim mujoco|symbolic]

Makes two small runs in a temporary folder (``oracle`` and ``reference`` on obstacles/1, and
``reference`` with every scoop coming up empty on obstacles/1 and distance/1), serves them with
``quarc serve --port 0``, opens each page in Debian's chromium and writes ``web-run.png``,
``web-episode.png``, ``web-compare.png`` and ``web-play.png`` (a game started from the index,
after one refused choice) into ``--out``.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))

from web_helpers import CHROMIUM, CHROMIUM_ARGS, Quarc, screenshot  # noqa: E402


def _run(out: Path, sim: str, **kw) -> None:
    from quarc.eval.runner import EvalConfig, run_eval

    opts = {"tasks": "quarc", "sim": sim, "image_size": (640, 360) if sim == "mujoco" else None, "progress": False,
            "cache": "off", **kw}
    run_eval(EvalConfig(out=str(out), **opts), log=lambda m: None)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(ROOT / "docs" / "images"))
    ap.add_argument("--sim", default="mujoco", choices=["mujoco", "symbolic"])
    args = ap.parse_args()
    import os

    from playwright.sync_api import sync_playwright

    os.environ["QUARC_SCREENSHOTS"] = str(Path(args.out).resolve())
    import web_helpers

    web_helpers.SHOTS = os.environ["QUARC_SCREENSHOTS"]
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        runs = tmp / "runs"
        _run(runs / "oracle-vs-reference", args.sim, planners=["oracle", "reference"], task_ids=["obstacles/1"])
        _run(runs / "scoops-fail", "symbolic", planners=["reference"], task_ids=["obstacles/1", "distance/1"],
             faults={"scoop-empty": 1.0})
        server = Quarc("serve", "runs", "--port", "0", cwd=tmp)
        try:
            with sync_playwright() as p:
                b = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
                page = b.new_context(viewport={"width": 1440, "height": 900}).new_page()
                page.goto(server.origin + "/runs/scoops-fail/")
                screenshot(page, tmp, "run")
                page.goto(server.origin + "/runs/oracle-vs-reference/episodes/reference__obstacles__1__0.html")
                page.wait_for_load_state("load")
                page.keyboard.press("ArrowRight")
                page.keyboard.press("ArrowRight")
                page.locator("#stepper").scroll_into_view_if_needed()
                page.wait_for_timeout(300)
                screenshot(page, tmp, "episode")
                page.goto(server.origin + "/compare?a=oracle-vs-reference&pa=reference&b=scoops-fail&pb=reference")
                screenshot(page, tmp, "compare")
                page.goto(server.origin + "/")
                page.select_option('#launch select[name="sim"]', args.sim)
                page.fill('#launch input[name="task"]', "obstacles/1")
                with page.expect_navigation():
                    page.click('#launch button[type="submit"]')
                page.wait_for_selector('#choices button[data-skill="grasp_spoon"]', timeout=120000)
                with page.expect_navigation(timeout=60000):
                    page.click('#choices button[data-skill="grasp_spoon"]')  # refused: the white bowl is in the way
                page.wait_for_selector("#feedback", timeout=60000)
                if args.sim == "mujoco":
                    page.wait_for_function("() => { const i = document.querySelector('#camera'); "
                                           "return i && i.complete && i.naturalWidth > 0; }", timeout=30000)
                screenshot(page, tmp, "play")
                b.close()
        finally:
            server.stop()
    for name in ("run", "episode", "compare", "play"):
        print(Path(args.out) / f"web-{name}.png")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
