"""quarc: the QuARC benchmark (Quantity, Analysis, Relative positioning, Collision) and its planners.

Importing this package is cheap: it loads no simulator, renderer or model. The parts live in
sub-packages named after the nouns of the paper, in layers (README, "How it is built"):

- :mod:`quarc.tasks`    task schema, the QuARC v1 reader, the suite format, the built-in suite
- :mod:`quarc.world`    symbolic world state, predicates, skill preconditions and effects, the judge
- :mod:`quarc.sim`, :mod:`quarc.skills`  the MuJoCo scene and the skills executed in it
- :mod:`quarc.models`   model backends behind one interface
- :mod:`quarc.planners` planners behind one interface, looked up by name
- :mod:`quarc.suites`   the suites' generators, the variant makers, loading a source checked by the judge
- :mod:`quarc.eval`     the closed-loop episode, the benchmark runner, plan replay, reports
- :mod:`quarc.apps`     the ``quarc`` command, benchmarks, the demo, the web app
- :mod:`quarc.registry` the plugin registry every lookup by name goes through
"""

__version__ = "0.1.0"

__all__ = ["__version__"]
