"""The QuARC scene in MuJoCo: scene builders, handles, physics, IK, reading the world state,
rendering; the sim core, below the skills (:mod:`quarc.skills`) and the robot that runs them
(:mod:`quarc.robot`, where ``MujocoWorld`` lives). Nothing here imports either.

Nothing here is imported by ``import quarc``; the modules that build or step a scene import
MuJoCo and NumPy, :mod:`quarc.apps.sim_commands` only when a command runs.
"""
