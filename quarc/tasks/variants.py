"""Robustness variants of a built-in task: other phrasings of its instruction and jittered
layouts of its bowls (``quarc eval --paraphrases K``, ``--jitter N``).

A variant is a task of its own, with its own id, so that everything keyed by task (episodes,
traces, ``--resume``, the checks of ``results.jsonl``) keys it apart from the task it varies:
``general_easy/3~p2`` is the third phrasing of ``general_easy/3``, ``~j1`` its second layout,
``~p2j1`` both. Index 0 is the task's own instruction or layout, so ``--paraphrases 3`` runs the
task's instruction and two other phrasings. The variant carries ``variant_of``, ``paraphrase``
and ``jitter`` (:class:`~quarc.tasks.model.Task`), which the rows carry on and the table,
``summary.json`` and the report use for the mean and the worst of the variants of each task.

The makers live with the generators that wrote the tasks (they phrase from the generators'
templates and re-verify with the judge, layers above this one); they are found by name here
(:data:`VARIANTS`): ``paraphrase(task, k, seed) -> [instruction, ...]`` and ``jitter(task, n,
seed) -> [bowls, ...]``, each of length ``k`` / ``n`` with the task's own first, each checked to
keep the task's goal, its constraints and its typical mistakes failing, or a
:class:`~quarc.errors.QuarcError` with one line (a source whose instructions were not made from
templates, a task no layout can be jittered for); and ``combination(task, variants)``, which
checks each pairing of another phrasing with another layout again the same way.
"""

from __future__ import annotations

from dataclasses import replace

from quarc.registry import Registry
from quarc.tasks.model import Task

SEP = "~"
#: Where the two kinds of variant are made (registered by name: they live in the apps layer).
VARIANTS = Registry("task variant", group="quarc.task_variants")
VARIANTS.register("paraphrase", "quarc.suites.paraphrase:phrasings",
                  description="other phrasings of the instruction, from the generator's templates")
VARIANTS.register("jitter", "quarc.suites.jitter:layouts",
                  description="the bowls moved within their constraint's region, re-verified")
VARIANTS.register("combination", "quarc.suites.variant_checks:check_combinations",
                  description="each pairing of another phrasing with another layout, verified again")
#: At most this many phrasings or layouts per task.
MAX_VARIANTS = 10


def variant_id(base: str, paraphrase: int | None, jitter: int | None) -> str:
    return base + SEP + (f"p{paraphrase}" if paraphrase is not None else "") + (f"j{jitter}" if jitter is not None else "")


def base_id(task_id: str) -> str:
    """The id of the task a variant id varies (the id itself for a task that is no variant)."""
    return task_id.split(SEP, 1)[0]


def expand(task: Task, paraphrases: int = 0, jitter: int = 0, seed: int = 0) -> list[Task]:
    """The variants of ``task``: every phrasing (``paraphrases`` of them, 0: only its own) with
    every layout (``jitter``, 0: only its own); ``[task]`` when both are 0."""
    if not paraphrases and not jitter:
        return [task]
    texts = VARIANTS.load("paraphrase")(task, paraphrases, seed) if paraphrases else [task.instruction]
    layouts = VARIANTS.load("jitter")(task, jitter, seed) if jitter else [task.bowls]
    out = []
    for p, text in enumerate(texts):
        for j, bowls in enumerate(layouts):
            pi, ji = (p if paraphrases else None), (j if jitter else None)
            out.append(replace(task, id=variant_id(task.id, pi, ji), instruction=text, bowls=tuple(bowls),
                               variant_of=task.id, paraphrase=pi, jitter=ji))
    if paraphrases > 1 and jitter > 1:
        VARIANTS.load("combination")(task, out)
    return out


def expand_all(tasks, paraphrases: int = 0, jitter: int = 0, seed: int = 0) -> list[Task]:
    return [v for t in tasks for v in expand(t, paraphrases, jitter, seed)]
