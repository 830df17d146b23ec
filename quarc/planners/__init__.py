"""Planners behind one interface (:class:`quarc.planners.base.Planner`), looked up by name.

``create("oracle")`` builds a registered planner; ``names()`` lists them. Third-party planners
register through the ``quarc.planners`` entry-point group or :func:`register`.
"""

from quarc.planners.registry import PLANNERS, create, create_for_run, describe, factory, names, register

__all__ = ["PLANNERS", "create", "create_for_run", "describe", "factory", "names", "register"]
