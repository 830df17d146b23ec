"""quarc: the QuARC benchmark (Quantity, Analysis, Relative positioning, Collision) and its planners.

Importing this package is cheap: it loads no simulator, renderer or model. The parts live in
sub-packages named after the nouns of the paper:

- :mod:`quarc.tasks`    task schema, the QuARC v1 reader, the built-in suite and its generator
- :mod:`quarc.world`    symbolic world state, predicates, skill preconditions and effects, the judge
- :mod:`quarc.planners` planners behind one interface, looked up by name
- :mod:`quarc.eval`     the closed-loop episode runner and plan replay
"""

__version__ = "0.1.0"

__all__ = ["__version__"]
