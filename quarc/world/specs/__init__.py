"""One spec per skill of the paper's Appendix A (a module each, with ``SPEC``): the table that
both worlds, the oracle and the prompts read.

:func:`spec_for` is the lookup of a skill name: through :func:`quarc.tasks.skills.kind`, so
``move_to_red_bowl`` finds the ``move_to_<color>_bowl`` spec. A new skill is a name in the
vocabulary (:mod:`quarc.tasks.skills`), a module here and one in :mod:`quarc.skills` (MuJoCo).
"""

from __future__ import annotations

import pkgutil
from functools import lru_cache
from importlib import import_module
from typing import NamedTuple

from quarc.tasks.skills import kind
from quarc.world.affordance import Affordance
from quarc.world.layout import Layout
from quarc.world.specs.base import Course, Situation, SkillSpec, not_a_skill, unknown
from quarc.world.state import WorldState


@lru_cache(maxsize=None)
def specs() -> dict[str, SkillSpec]:
    """Every spec, by kind (found once: each module of this package that defines ``SPEC``)."""
    out: dict[str, SkillSpec] = {}
    for m in sorted(pkgutil.iter_modules(__path__), key=lambda m: m.name):
        spec = getattr(import_module(f"{__name__}.{m.name}"), "SPEC", None)
        if spec is None:
            continue
        if spec.name in out:
            raise RuntimeError(f"two specs for {spec.name!r} (quarc.world.specs.{m.name} and another)")
        out[spec.name] = spec
    return out


@lru_cache(maxsize=4096)
def spec_for(skill: str) -> SkillSpec | None:
    """The spec of a canonical skill name, None when it names no skill."""
    k = kind(skill)
    return None if k is None else specs().get(k)


def descriptions() -> dict[str, str]:
    """The prompt's line for each kind of skill."""
    return {k: s.description for k, s in specs().items()}


class Attempt(NamedTuple):
    """A skill about to be executed: its spec (None when the name is no skill), the situation,
    its preconditions there and the course the execution takes."""

    spec: SkillSpec | None
    situation: Situation
    affordance: Affordance
    course: Course


def attempt(skill: str, state: WorldState, layout: Layout, affordance: Affordance | None = None) -> Attempt:
    """What executing ``skill`` in ``state`` will do, for any world (``affordance``: its
    preconditions there, when already checked)."""
    spec = spec_for(skill)
    sit = Situation.of(skill, state, layout)
    if spec is None:
        return Attempt(None, sit, affordance or Affordance(skill, (not_a_skill(skill),)), unknown(skill))
    if affordance is None:
        from quarc.world.fixes import truthful  # fixes simulates with the specs: imported when used

        aff = spec.check(sit)
        aff = aff if aff.feasible else truthful(aff, state, layout)
    else:
        aff = affordance
    return Attempt(spec, sit, aff, spec.course(sit, aff))
