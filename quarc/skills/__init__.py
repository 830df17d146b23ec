"""The skills of the paper's Appendix A, one module per skill.

Each module has ``path(cfg, ...)``, the skill's end-effector waypoints as plain data
(:mod:`quarc.skills.path`), computed from the scene configuration and bowl positions, and
``run(world, affordance, skill)``, which executes it in a :class:`quarc.sim.world.MujocoWorld`
with the shared :mod:`quarc.skills.executor` and returns ``(effect, no_effect)``. What happens
when a skill runs although its preconditions fail mirrors :mod:`quarc.world.dynamics`.
Importing this package imports nothing heavy; ``executor`` needs NumPy.
"""
