"""First paint of a run's page in the web app, in Debian's chromium (the figures of docs/PERFORMANCE.md).

    python docs/first_paint.py RUNS_FOLDER RUN_ID [--repeats 7]
    python docs/first_paint.py RUNS_FOLDER --page 'compare?a=A&pa=oracle&b=B&pb=reference'

Serves RUNS_FOLDER with ``quarc serve --port 0`` and opens ``/runs/RUN_ID/`` (or ``--page``, any
page of the app) in a fresh browser context each time: the first load (the server reads and tabulates results.jsonl) and then warm
loads. Prints, per load, the first contentful paint, DOMContentLoaded and load (ms from the
navigation's start), the HTML's size and the rows in the episode table (or compare's task table); then the medians of the
warm loads, as JSON.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))

from web_helpers import CHROMIUM, CHROMIUM_ARGS, Quarc  # noqa: E402

TIMES = """() => {
  const nav = performance.getEntriesByType('navigation')[0];
  const fcp = performance.getEntriesByType('paint').find(e => e.name === 'first-contentful-paint');
  return {fcp_ms: fcp ? Math.round(fcp.startTime) : null, dcl_ms: Math.round(nav.domContentLoadedEventEnd),
          load_ms: Math.round(nav.loadEventEnd), html_bytes: nav.transferSize || nav.encodedBodySize,
          episode_rows: document.querySelectorAll('#episodes tr[data-episode], #tasks tr.task').length};
}"""


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("folder")
    ap.add_argument("run", nargs="?", help="the run whose page is opened")
    ap.add_argument("--page", help="a page of the app instead, e.g. 'compare?a=A&pa=oracle&b=B&pb=reference'")
    ap.add_argument("--repeats", type=int, default=7)
    args = ap.parse_args()
    if not args.run and not args.page:
        ap.error("name a RUN or a --page")
    path = args.page if args.page else f"runs/{args.run}/"
    from playwright.sync_api import sync_playwright

    server = Quarc("serve", args.folder, "--port", "0")
    loads = []
    try:
        with sync_playwright() as p:
            b = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
            for _ in range(args.repeats + 1):
                ctx = b.new_context(viewport={"width": 1440, "height": 900})
                page = ctx.new_page()
                page.goto(f"{server.origin}/{path}", wait_until="load")
                page.wait_for_function("() => performance.getEntriesByType('paint')"
                                       ".some(e => e.name === 'first-contentful-paint')", timeout=10000)
                loads.append(page.evaluate(TIMES))
                ctx.close()
            b.close()
    finally:
        server.stop()
    warm = loads[1:]
    out = {"first_load": loads[0], "warm_loads": len(warm),
           "warm_median": {k: statistics.median(x[k] for x in warm) for k in ("fcp_ms", "dcl_ms", "load_ms")},
           "html_bytes": warm[-1]["html_bytes"], "episode_rows": warm[-1]["episode_rows"]}
    print(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
