"""The QuARC scene in MuJoCo: scene builders, handles, physics, reading the world state, rendering.

Nothing here is imported by ``import quarc``; :mod:`quarc.sim.world` (``MujocoWorld``) imports
MuJoCo and NumPy, :mod:`quarc.apps.sim_commands` only when a command runs.
"""
