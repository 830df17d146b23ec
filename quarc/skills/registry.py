"""Which module runs which skill (``move_to_<color>_bowl`` -> :mod:`quarc.skills.move_to_bowl`)."""

from __future__ import annotations

from importlib import import_module

from quarc.world import skills as S

MODULES = {
    S.GRASP_SPOON: "grasp_spoon", S.PUT_SPOON_BACK: "put_spoon_back", S.SCOOP: "scoop",
    S.DROP_FOOD: "drop_food", S.STIR: "stir", S.PULL_BOWL_CLOSER: "pull_bowl_closer",
    S.OPEN_DUMBWAITER: "open_dumbwaiter", S.CLOSE_DUMBWAITER: "close_dumbwaiter",
    S.PUT_BOWL_INTO_DUMBWAITER: "put_bowl_into_dumbwaiter", S.START_DUMBWAITER: "start_dumbwaiter",
    S.DONE: "done",
}


def module_name(skill: str) -> str | None:
    if S.move_target(skill) is not None:
        return "move_to_bowl"
    return MODULES.get(skill)


def module_for(skill: str):
    """The skill's module (with ``path(...)`` and ``run(world, affordance, skill)``), or None."""
    name = module_name(skill)
    return None if name is None else import_module(f"quarc.skills.{name}")
