"""The ids of robustness variants of a task: other phrasings of its instruction and jittered
layouts of its bowls (``quarc eval --paraphrases K``, ``--jitter N``; the makers are
:mod:`quarc.suites.variants`).

A variant is a task of its own, with its own id, so that everything keyed by task (episodes,
traces, ``--resume``, the checks of ``results.jsonl``) keys it apart from the task it varies:
``general_easy/3~p2`` is the third phrasing of ``general_easy/3``, ``~j1`` its second layout,
``~p2j1`` both. Index 0 is the task's own instruction or layout, so ``--paraphrases 3`` runs the
task's instruction and two other phrasings. The variant carries ``variant_of``, ``paraphrase``
and ``jitter`` (:class:`~quarc.tasks.model.Task`), which the rows carry on and the table,
``summary.json`` and the report use for the mean and the worst of the variants of each task.
"""

from __future__ import annotations

SEP = "~"
#: At most this many phrasings or layouts per task.
MAX_VARIANTS = 10


def variant_id(base: str, paraphrase: int | None, jitter: int | None) -> str:
    return base + SEP + (f"p{paraphrase}" if paraphrase is not None else "") + (f"j{jitter}" if jitter is not None else "")


def base_id(task_id: str) -> str:
    """The id of the task a variant id varies (the id itself for a task that is no variant)."""
    return task_id.split(SEP, 1)[0]
