"""The suites layer: the benchmark's own domain above the judge.

The generators of both built-in suites and their phrase templates (:mod:`~quarc.suites.generator`,
:mod:`~quarc.suites.plus_generator`, :mod:`~quarc.suites.plus_phrases`), the checks a generated
task passes (:mod:`~quarc.suites.verify`), the variant makers (:mod:`~quarc.suites.variants`:
:mod:`~quarc.suites.paraphrase`, :mod:`~quarc.suites.jitter`, :mod:`~quarc.suites.variant_checks`)
and the judge's validity check of any source (:mod:`~quarc.suites.validity`).

``load_tasks(src, seed=0)`` reads a suite name, a task file or a folder
(:func:`quarc.tasks.read_tasks`) and checks every task with the judge: whatever runs or shows
tasks loads them through it.
"""

from quarc.suites.validity import load_tasks

__all__ = ["load_tasks"]
