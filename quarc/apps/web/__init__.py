"""The local web app: runs (live while they are written), episodes, comparisons, and play.

``quarc serve FOLDER`` lists the runs under FOLDER; ``quarc eval --serve`` serves the run it
writes; ``quarc play`` lets a person be the planner (:mod:`quarc.planners.human`). Pages are
rendered on the server (Starlette, Jinja2, uvicorn); a few lines of script poll for what changed.
The app only reads run folders, serves nothing outside them, and binds to loopback unless told
otherwise. Importing this package imports no web framework: :mod:`quarc.apps.web.app` does.
"""
