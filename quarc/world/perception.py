"""Perception perturbations: an object detector that is wrong about the scene.

``quarc eval --perturb NAME[=P] ...`` changes the *object list* the planner is given (the
paper's detector output), never the scene: the image shows the truth, the skills act on the real
bowls (``move_to_red_bowl`` goes to the bowl that is really red), and the judge judges the real
effects. Each perturbation is drawn once per episode, with probability ``P``, from the run seed
and the task id (:func:`~quarc.world.faults.draw`), so the same seed perturbs the same episodes
in every world; the detector stays wrong for the whole episode.
"""

from __future__ import annotations

import random
from dataclasses import dataclass, replace

from quarc.tasks.model import TOFU, Task
from quarc.world.faults import draw, parse_rates


@dataclass(frozen=True)
class Perturbation:
    name: str
    meaning: str
    default: float = 0.5


PERTURBATIONS: dict[str, Perturbation] = {p.name: p for p in (
    Perturbation("miss-bowl", "one bowl is left out of the object list (it is still on the table and in the image)"),
    Perturbation("swap-colors", "two bowls' colour names are swapped in the object list"),
    Perturbation("wrong-topping", "one bowl's topping is named as another topping of the scene (or a made-up one)"),
)}

#: Toppings a detector may confuse a topping with, when the scene has no other.
CONFUSIONS = ("red beans", "mung beans", "taro balls", "kidney beans", "bubble")


def parse_perturbations(items) -> dict[str, float]:
    return parse_rates(items, PERTURBATIONS, "perturbation")


def _rng(seed: int, task_id: str, name: str) -> random.Random:
    return random.Random(f"{seed}|{task_id}|{name}|which")


def perceive(task: Task, rates: dict[str, float], seed: int) -> tuple[list[str], list[dict]]:
    """The object list a perturbed detector reports for ``task``, and what was perturbed
    (``[{"perturbation": name, "detail": ...}]``, empty when nothing was)."""
    bowls = list(task.bowls)
    applied: list[dict] = []
    for name, p in rates.items():
        if p <= 0.0 or draw(seed, task.id, 0, f"perturb:{name}") >= p:
            continue
        rng = _rng(seed, task.id, name)
        if name == "miss-bowl" and len(bowls) > 1:
            b = rng.choice(bowls)
            bowls = [x for x in bowls if x is not b]
            applied.append({"perturbation": name, "detail": f"the {b.color} bowl is not listed"})
        elif name == "swap-colors" and len(bowls) > 1:
            i, j = sorted(rng.sample(range(len(bowls)), 2))
            a, b = bowls[i], bowls[j]
            bowls[i], bowls[j] = replace(a, color=b.color), replace(b, color=a.color)
            applied.append({"perturbation": name, "detail": f"the {a.color} and {b.color} bowls are listed under each other's colour"})
        elif name == "wrong-topping":
            with_food = [k for k, b in enumerate(bowls) if not b.tofu and b.toppings]
            if not with_food:
                continue
            k = rng.choice(with_food)
            b = bowls[k]
            t = rng.choice(b.toppings)
            present = {x.name for x in b.toppings}
            scene = sorted({x.name for o in bowls for x in o.toppings} - present)
            pool = scene or [c for c in CONFUSIONS if c not in present and c != TOFU]
            wrong = rng.choice(pool)
            bowls[k] = replace(b, toppings=tuple(replace(x, name=wrong) if x is t else x for x in b.toppings))
            applied.append({"perturbation": name, "detail": f"the {b.color} bowl's {t.name} are listed as {wrong}"})
    if not applied:
        return task.object_list(), []
    return [b.describe() for b in bowls], applied
