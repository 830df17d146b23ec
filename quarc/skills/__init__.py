"""How the Panda does each skill of the paper's Appendix A in MuJoCo: one module per skill.

Each skill module names the kind it implements (``SKILL``, a kind of
:func:`quarc.tasks.skills.kind`: its spec in :mod:`quarc.world.specs` says what it needs and
which course an execution takes) and has ``path(cfg, ...)``, the skill's end-effector waypoints
as plain data (:mod:`quarc.skills.path`), computed from the scene configuration and bowl
positions; ``reach_path(cfg, x, y)`` when the skill's reach decides whether it can be done at a
bowl; and ``run(ctx, situation, course)``, which executes the course the spec chose (every one
but "no effect") through a :class:`quarc.skills.context.SkillContext` and returns the effect
sentence. :mod:`quarc.skills.registry` finds them; :mod:`quarc.robot` runs them.

Pure Python: importing any of these modules imports neither MuJoCo nor NumPy.
"""
