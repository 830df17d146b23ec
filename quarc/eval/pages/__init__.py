"""The pages of a run, one set of autoescaped Jinja2 templates for both places a run is read:
the web app (:mod:`quarc.apps.web`, which serves them live) and ``report.html`` (the static
export :mod:`quarc.eval.report` writes beside the results, opened from disk with no server).

They live in the evaluation layer so that the report's writer reaches them without importing
the app (the app sits above and imports them from here). The view code (:mod:`.views`) turns a
run's rows, configuration and traces into what the templates show; nothing here scores.

A static page inlines the app's style sheet and script (no server, no network) and carries its
content security policy in a meta tag: no script runs but that one, by its hash.
"""

from __future__ import annotations

import base64
import functools
import hashlib
from pathlib import Path

from quarc.eval.pages import views

HERE = Path(__file__).parent
TEMPLATES = HERE / "templates"
STATIC = HERE / "static"
#: The assets the app serves under /static/ (and a static page inlines): name -> media type.
ASSETS = {"app.js": "text/javascript; charset=utf-8", "style.css": "text/css; charset=utf-8"}


@functools.cache
def asset(name: str) -> str:
    """The text of a static asset (``app.js``, ``style.css``)."""
    if name not in ASSETS:
        raise KeyError(name)
    return (STATIC / name).read_text("utf-8")


@functools.cache
def static_csp() -> str:
    """The content security policy of a static page (a meta tag: the pages are opened from disk).
    As the app's: nothing from elsewhere, images and videos of the run folder (the plots inlined
    as data), and no script but the page's own inlined one (by its hash), so that no markup a
    task, planner or model name might smuggle in could run."""
    digest = base64.b64encode(hashlib.sha256(asset("app.js").encode("utf-8")).digest()).decode()
    return ("default-src 'none'; img-src 'self' data:; media-src 'self'; style-src 'unsafe-inline'; "
            f"script-src 'sha256-{digest}'; base-uri 'none'; form-action 'none'")


def environment(*extra: str | Path):
    """The template environment: the run's pages, and the templates in ``extra`` folders (the
    app's own pages: the run list, compare, play), autoescaped, with the helpers they share."""
    from jinja2 import Environment, FileSystemLoader, select_autoescape  # when a page renders: `import quarc` stays cheap

    loader = FileSystemLoader([str(p) for p in extra] + [str(TEMPLATES)])  # the first folder that has a name wins
    env = Environment(loader=loader, autoescape=select_autoescape(["html"]))
    env.globals.update(fmt=views.fmt_seconds, verdict=views.verdict_span, categories=views.CATEGORIES,
                       unsolvable_text=views.unsolvable_text)
    return env
