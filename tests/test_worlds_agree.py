"""The symbolic world and MuJoCo (fast physics) give the same verdicts: success, and the kind of
each reason, on a compact corpus of wrong plans (every category meets every kind of mistake).

Details may differ (how many balls a flick spills); the kinds may not: a plan that fails for a
spill in one world and passes in the other would score differently by world.
"""

from __future__ import annotations

import pytest

pytest.importorskip("mujoco")

from quarc.eval.replay import replay  # noqa: E402
from quarc.world.reasons import reason_kind, verdict_kinds  # noqa: E402

from wrong_plans import compact_corpus  # noqa: E402

#: The plan of issue 12, case 6: the first scoop is too far and flicks food onto the table; the
#: bowl is then pulled over that food. The spill stays a spill in both worlds.
SPILL_THEN_PULL = ["grasp_spoon", "move_to_green_bowl", "scoop", "put_spoon_back", "move_to_green_bowl",
                   "pull_bowl_closer", "grasp_spoon", "move_to_green_bowl", "scoop", "move_to_purple_bowl",
                   "drop_food", "put_spoon_back", "DONE"]


def _kinds(task, plan, sim):
    ep, _ = replay(task, plan, sim=sim, **({"physics": "fast"} if sim == "mujoco" else {}))
    return verdict_kinds(ep.verdict.reasons)


def _corpus(builtin):
    return compact_corpus(builtin.tasks, per_category=4)


def test_the_corpus_meets_every_kind_of_mistake(builtin):
    kinds = {k for _, k, _ in _corpus(builtin)}
    from wrong_plans import MUTATIONS

    assert kinds == set(MUTATIONS)


@pytest.mark.parametrize("i", range(20))
def test_wrong_plans_get_the_same_verdict_in_both_worlds(builtin, i):
    tid, kind, plan = _corpus(builtin)[i]
    t = builtin.get(tid)
    assert _kinds(t, plan, "mujoco") == _kinds(t, plan, "symbolic"), (tid, kind, plan)


@pytest.mark.shared
def test_food_spilled_before_a_pull_stays_spilled(v1):
    t = v1.get("distance/7")
    sym = _kinds(t, SPILL_THEN_PULL, "symbolic")
    assert sym == (False, ("spill", "too many steps"))
    assert _kinds(t, SPILL_THEN_PULL, "mujoco") == sym


def test_every_reason_of_the_judge_has_a_kind(builtin):
    from quarc.eval.replay import replay as run

    seen = set()
    for tid, _, plan in _corpus(builtin):
        ep, _ = run(builtin.get(tid), plan)
        for r in ep.verdict.reasons:
            assert reason_kind(r) != "other", r
            seen.add(reason_kind(r))
    assert {"spill", "too few scoops"} <= seen
