"""The Panda at work in the MuJoCo scene: the skills' paths (:mod:`quarc.skills`) tracked by IK in
physics, their reach, and :class:`~quarc.robot.world.MujocoWorld`, the world interface on top.

- :mod:`quarc.robot.executor`  tracks a skill path with the arm (IK, servos, feed-forward)
- :mod:`quarc.robot.reach`     ``IKLayout``: reach along the skills' paths, blocking from swept geometry
- :mod:`quarc.robot.world`     ``MujocoWorld``: reset, state, check, execute, render, video
- :mod:`quarc.robot.toolkit`   the :class:`~quarc.skills.context.SkillContext` the skills run on
- :mod:`quarc.robot.events`    the handler of each waypoint :class:`~quarc.skills.path.Event`
- :mod:`quarc.robot.collisions` bowls struck on a path, knocked over, falling
- :mod:`quarc.robot.ticks`     what happens at every control tick
- :mod:`quarc.robot.memory`    what an episode remembers besides the physics, and the state read off it

Importing any of these imports MuJoCo and NumPy; ``import quarc`` imports none of them.
"""
