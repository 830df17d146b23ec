"""Robustness variants of a built-in task (``quarc eval --paraphrases K``, ``--jitter N``): every
other phrasing of its instruction with every jittered layout of its bowls, each a task of its own
with a variant id (:mod:`quarc.tasks.variants`).

The makers phrase from the generators' templates and re-verify with the judge:
:func:`quarc.suites.paraphrase.phrasings` (``task, k, seed -> [instruction, ...]``) and
:func:`quarc.suites.jitter.layouts` (``task, n, seed -> [bowls, ...]``), each of length ``k`` /
``n`` with the task's own first, each checked to keep the task's goal, its constraints and its
typical mistakes failing, or a :class:`~quarc.errors.QuarcError` with one line (a source whose
instructions were not made from templates, a task no layout can be jittered for); and
:func:`quarc.suites.variant_checks.check_combinations`, which checks each pairing of another
phrasing with another layout again the same way.
"""

from __future__ import annotations

from dataclasses import replace

from quarc.suites.jitter import layouts
from quarc.suites.paraphrase import phrasings
from quarc.suites.variant_checks import check_combinations
from quarc.tasks.model import Task
from quarc.tasks.variants import variant_id


def expand(task: Task, paraphrases: int = 0, jitter: int = 0, seed: int = 0) -> list[Task]:
    """The variants of ``task``: every phrasing (``paraphrases`` of them, 0: only its own) with
    every layout (``jitter``, 0: only its own); ``[task]`` when both are 0."""
    if not paraphrases and not jitter:
        return [task]
    texts = phrasings(task, paraphrases, seed) if paraphrases else [task.instruction]
    bowl_sets = layouts(task, jitter, seed) if jitter else [task.bowls]
    out = []
    for p, text in enumerate(texts):
        for j, bowls in enumerate(bowl_sets):
            pi, ji = (p if paraphrases else None), (j if jitter else None)
            out.append(replace(task, id=variant_id(task.id, pi, ji), instruction=text, bowls=tuple(bowls),
                               variant_of=task.id, paraphrase=pi, jitter=ji))
    if paraphrases > 1 and jitter > 1:
        check_combinations(task, out)
    return out


def expand_all(tasks, paraphrases: int = 0, jitter: int = 0, seed: int = 0) -> list[Task]:
    return [v for t in tasks for v in expand(t, paraphrases, jitter, seed)]
