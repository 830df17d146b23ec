"""A compact corpus of wrong plans: the typical ways a planner goes wrong, made from references.

Each mutation is a mistake a planner makes (skipping the pull of a far or blocking bowl, moving
to the wrong bowl, leaving out or swapping a step, scooping twice without dropping, stopping at
once, scooping a far bowl before pulling it and then recovering); :func:`compact_corpus` takes a few tasks of each category and cycles the mutations over
them, so that every category meets every kind of mistake in a few dozen plans.
"""

from __future__ import annotations

import random

MUTATIONS = ("no_pull", "wrong_bowl", "drop_step", "swap_adjacent", "double_scoop", "only_done", "far_scoop_first")


def mutate(task, kind: str) -> list[str] | None:
    a = list(task.answer)
    rng = random.Random(f"{task.id}:{kind}")
    if kind == "no_pull":
        if "pull_bowl_closer" not in a:
            return None
        i = a.index("pull_bowl_closer")
        return a[: i - 1] + a[i + 1:]
    if kind == "wrong_bowl":
        moves = [s for s in a if s.startswith("move_to_")]
        others = [c for c in task.colors if moves and f"move_to_{c}_bowl" != moves[0]]
        if not others:
            return None
        new = f"move_to_{rng.choice(others)}_bowl"
        return [new if s == moves[0] else s for s in a]
    if kind == "drop_step":
        j = rng.randrange(len(a) - 1)
        return a[:j] + a[j + 1:]
    if kind == "swap_adjacent":
        k = rng.randrange(len(a) - 2)
        b = list(a)
        b[k], b[k + 1] = b[k + 1], b[k]
        return b
    if kind == "double_scoop":
        if "scoop" not in a:
            return None
        i = a.index("scoop")
        return a[: i + 1] + ["scoop"] + a[i + 1:]
    if kind == "only_done":
        return ["DONE"]
    if kind == "far_scoop_first":  # scoops the far bowl before pulling it (a flick), then does the reference
        if "pull_bowl_closer" not in a:
            return None
        far = a[a.index("pull_bowl_closer") - 1]
        return ["grasp_spoon", far, "scoop", "put_spoon_back", *a]
    raise ValueError(kind)


def compact_corpus(tasks, per_category: int = 5) -> list[tuple[str, str, list[str]]]:
    """(task id, mutation, plan) for ``per_category`` tasks of each category, mutations cycled."""
    out = []
    by_cat: dict = {}
    for t in tasks:
        by_cat.setdefault(t.category, []).append(t)
    k = 0  # the mutations are cycled across categories, so that a few plans meet them all
    for cat, ts in by_cat.items():
        for t in ts:
            if sum(1 for o in out if o[0].startswith(cat.key + "/")) >= per_category:
                break
            for _ in range(len(MUTATIONS)):
                kind = MUTATIONS[k % len(MUTATIONS)]
                k += 1
                plan = mutate(t, kind)
                if plan is not None and plan != list(t.answer):
                    out.append((t.id, kind, plan))
                    break
    return out
