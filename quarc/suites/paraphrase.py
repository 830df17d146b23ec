"""Other phrasings of a generated task's instruction, from the generator's own templates
(``quarc eval --paraphrases K``).

A phrasing is not a rewrite of the text: the task's structured spec is read back from its
reference (:func:`quarc.suites.variant_checks.plan_of`: the orders, their counts, the bowl sent up,
the bowl sent up first) and from the words that carry a constraint (the spatial phrase and
whether it names the source or the target, whether the amount is a number or left open), and
the instruction is drawn again from the templates of the generator that made the task
(:mod:`quarc.suites.generator` for ``quarc``, :func:`quarc.suites.plus_generator._words` for
``quarc-plus``) with a seeded random source of its own. Each phrasing is then checked
(:func:`quarc.suites.variant_checks.check_variant`): its spec reads back the same, its goal is the
task's (the same scoops, the same count named or left open, the same bowl sent up), it poses the
same constraints, the reference succeeds and every typical mistake fails. A draw that fails a
check is dropped and another drawn (as the generator does): some templates read otherwise for
the judge ("Scoop taro balls from ..." names no count where the task's words name one scoop).

Tasks not made by a generator (the v1 files, a folder of one's own) are refused: their words
were not drawn from templates, so no phrasing can be shown to mean the same.
"""

from __future__ import annotations

import random
import re
from dataclasses import replace

from quarc.suites import generator as G
from quarc.suites.plus_generator import Plan, _noun, _words
from quarc.suites.plus_phrases import _ORDINALS, Phrase, _measures
from quarc.suites.variant_checks import NotTemplated, check_variant, plan_of, typical_mistakes
from quarc.errors import QuarcError
from quarc.tasks.model import Category, Task
from quarc.tasks.variants import MAX_VARIANTS
from quarc.world.goal import named_scoops
from quarc.world.layout import DEFAULT_LAYOUT

#: Draws tried per phrasing before the templates are taken to hold no other phrasing.
_TRIES = 60


def generator_tier(task: Task, flag: str = "--paraphrases") -> str:
    """``plus`` or ``quarc``: the generator that made ``task`` (a built-in suite, or fresh from it)."""
    if task.source == "suite:quarc-plus" or task.source.startswith("generator:tier=plus:"):
        return "plus"
    if task.source == "suite:quarc" or task.source.startswith("generator:seed="):
        return "quarc"
    raise NotTemplated(f"{flag}: {task.id} was not made by quarc's generators (source {task.source or 'a file'}), so "
                       "no template says what it may vary; it is for the built-in suites quarc and quarc-plus")


# --- quarc-plus ------------------------------------------------------------------------------
def _plus_phrase(task: Task, plan: Plan) -> tuple[Phrase | None, str | None]:
    """The spatial phrase of ``task``'s instruction (kept word for word) and the role it names."""
    if "relative" not in task.constraints:
        return None, None
    o = plan.orders[0]
    words = [re.escape(w) for w in _measures(DEFAULT_LAYOUT)] + [r"between the [a-z]+ and the [a-z]+ bowl"]
    for role, bowl, before in (("source", o.src, f"of {o.topping} from "), ("target", o.dst, "into ")):
        noun = re.escape(_noun(bowl))
        pat = (rf"{re.escape(before)}(the {noun} (?:{'|'.join(words)})|the second {noun} "
               rf"(?:{'|'.join(map(re.escape, _ORDINALS))}))")
        m = re.search(pat, task.instruction)
        if m:
            return Phrase(m.group(1), bowl.color, ""), role
    raise NotTemplated(f"{task.id}: no spatial phrase of the tier's templates in its instruction")


def _plus_spec(task: Task):
    plan = plan_of(task)
    phrase, role = _plus_phrase(task, plan)
    return plan, phrase, role, "quantity" in task.constraints


def _plus_draw(task: Task, rng: random.Random) -> str:
    plan, phrase, role, quantity = _plus_spec(task)
    return _words(rng, None, plan, phrase, role, quantity)


def _plus_key(task: Task):
    plan, phrase, role, quantity = _plus_spec(task)
    return plan.steps(), phrase.text if phrase else None, role


# --- quarc -----------------------------------------------------------------------------------
def _relation(task: Task) -> tuple[str, str | None, str, str]:
    """(relation, anchor, the phrase, role) of a Relative Positioning task of ``quarc``."""
    m = re.search(r"the bowl (?:beside|next to) the ([a-z]+) bowl", task.instruction)
    anchor = m.group(1) if m else None
    for rel in G.WHERE_PHRASES:
        for where in G.where_phrases(rel, anchor):
            if where and where in task.instruction:
                role = "target" if (f"into {where}." in task.instruction or f"over to {where}." in task.instruction) \
                    else "source"
                return rel, anchor, where, role
    raise NotTemplated(f"{task.id}: no spatial phrase of the generator's templates in its instruction")


def _quantity_food(task: Task, src) -> list[str]:
    top = src.toppings[0].name
    if any(b is not src and b.toppings and b.toppings[0].name == top for b in task.bowls):
        return [top]
    kinds = {G.TOPPINGS[b.toppings[0].name][1] for b in task.bowls if b.toppings}
    return ["toppings"] if len(kinds) > 1 or None in kinds else ["toppings", next(iter(kinds))]


def _quarc_draw(task: Task, rng: random.Random) -> str:
    plan = plan_of(task)
    if len(plan.orders) != 1:
        raise NotTemplated(f"{task.id}: a task of the quarc suite has one order")
    o, bowls, n = plan.orders[0], list(task.bowls), named_scoops(task.instruction)
    cat = task.category
    if cat is Category.RELATIVE:
        rel, anchor, _where, role = _relation(task)
        where = rng.choice(G.where_phrases(rel, anchor))
        if role == "source":
            dest = G._dest_words(bowls, o.dst, rng)
            return rng.choice([f.format(top=o.topping, where=where, dest=dest) for f in G.RELATIVE_SOURCE_FORMS])
        food = G._food_words(bowls, o.src, rng)
        return rng.choice([f.format(food=food, src=o.src.color, where=where) for f in G.RELATIVE_TARGET_FORMS])
    dest = G._dest_words(bowls, o.dst, rng)
    if cat is Category.QUANTITY:
        food = rng.choice(_quantity_food(task, o.src))
        return rng.choice(G._quantity_forms(G._amount_phrase(rng, n, food), food, dest, n))
    food = G._food_words(bowls, o.src, rng)
    amount = G._amount_phrase(rng, n, food)
    if cat is Category.SEMANTIC:
        text = rng.choice([f.format(amount=amount, dest=dest) for f in G.SEMANTIC_FORMS])
        return text.rstrip(".?") + rng.choice(G.SEMANTIC_SEND) if plan.send else text
    if cat is Category.REACHABILITY:
        return rng.choice([f.format(amount=amount, food=food, dest=dest, times=G._times(n)) for f in G.REACH_FORMS])
    text = rng.choice([f.format(amount=amount, dest=dest) for f in G.COLLISION_FORMS])
    return text + rng.choice(G.COLLISION_SEND if plan.send else G.COLLISION_END)


def _quarc_key(task: Task):
    key = (plan_of(task).steps(), named_scoops(task.instruction))
    if task.category is Category.RELATIVE:
        rel, anchor, _where, role = _relation(task)
        key += (rel, anchor, role)
    return key


_TIERS = {"plus": (_plus_draw, _plus_key), "quarc": (_quarc_draw, _quarc_key)}


def phrasings(task: Task, k: int, seed: int = 0) -> list[str]:
    """``k`` instructions for ``task``: its own, then ``k - 1`` other phrasings drawn from its
    generator's templates (the same for the same task, ``k`` and ``seed``), each checked to mean
    the same goal; a :class:`~quarc.errors.QuarcError` with one line when that cannot be done."""
    if not 1 <= k <= MAX_VARIANTS:
        raise QuarcError(f"--paraphrases must be 1..{MAX_VARIANTS}, not {k}")
    draw, key = _TIERS[generator_tier(task)]
    want = key(task)
    mistakes = typical_mistakes(task)
    out = [task.instruction]
    for i in range(1, k):
        for attempt in range(_TRIES):
            text = draw(task, random.Random(f"quarc-paraphrase:{seed}:{task.id}:{i}:{attempt}"))
            if text in out:
                continue
            variant = replace(task, instruction=text)
            try:
                same = key(variant) == want
            except NotTemplated:
                same = False
            if same and check_variant(task, variant, mistakes) is None:
                out.append(text)
                break
            # a template that reads otherwise (a form that names no count where the task names one,
            # a spatial word the constraint check does not know) is drawn again, as the generator does
        else:
            raise QuarcError(f"--paraphrases {k}: the templates hold only {len(out)} phrasing(s) of {task.id} that "
                             "mean the same goal")
    return out
