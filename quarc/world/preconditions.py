"""The affordance check: the preconditions of a skill in a state, with structured feedback.

``check(state, skill)`` evaluates the needs of the skill's spec (:mod:`quarc.world.specs`) and
returns an :class:`Affordance`; each :class:`Failure` names the skill, the predicate that
failed, why, and what would fix it. Its ``str`` is the feedback sentence the affordance-guided
planner puts into its next prompt.
"""

from __future__ import annotations

from quarc.world.affordance import Affordance, Failure
from quarc.world.fixes import truthful
from quarc.world.layout import DEFAULT_LAYOUT, Layout
from quarc.world.specs import spec_for
from quarc.world.specs.base import Situation, not_a_skill
from quarc.world.state import WorldState

__all__ = ["Affordance", "Failure", "check"]


def check(s: WorldState, skill: str, layout: Layout = DEFAULT_LAYOUT, explain: bool = True) -> Affordance:
    """Evaluate the preconditions of ``skill`` (a canonical skill name) in state ``s``. With
    ``explain`` (the default) every fix is made true in ``s`` (:func:`quarc.world.fixes.truthful`);
    searches that read only feasibility pass False."""
    spec = spec_for(skill)
    if spec is None:
        return Affordance(skill, (not_a_skill(skill),))
    aff = spec.check(Situation.of(skill, s, layout))
    return truthful(aff, s, layout) if explain and not aff.feasible else aff
