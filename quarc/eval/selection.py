"""Which episodes a run holds: its tasks, read from the source and selected, and the
``(planner, task, seed)`` keys of its episodes."""

from __future__ import annotations

from quarc.errors import QuarcError
from quarc.eval import results
from quarc.eval.results import EpisodeKey
from quarc.eval.runconfig import EvalConfig
from quarc.planners.registry import needs_model
from quarc.suites import load_tasks
from quarc.suites.variants import expand_all


def select_tasks(cfg: EvalConfig):
    """The task source of the run and its tasks: those selected (categories, ids, at most ``limit``
    per category), each with its phrasings and layouts when the run asks for them. Nothing is kept
    aside: the episodes run in this process are given the tasks (:class:`~quarc.eval.worker.Worker`)."""
    ts = load_tasks(cfg.tasks)
    tasks = ts.select(categories=cfg.categories or None, ids=cfg.task_ids or None)
    if cfg.limit is not None:
        per: dict = {}
        kept = []
        for t in tasks:
            per[t.category] = per.get(t.category, 0) + 1
            if per[t.category] <= cfg.limit:
                kept.append(t)
        tasks = kept
    if tasks and (cfg.paraphrases or cfg.jitter):
        tasks = expand_all(tasks, cfg.paraphrases, cfg.jitter, cfg.variant_seed)
    if not tasks:
        if not ts.tasks and ts.invalid:
            first = ts.invalid[0]
            raise QuarcError(f"{ts.source} holds no usable task: {len(ts.invalid)} invalid (the first, {first.id}: "
                             f"{first.error}; all: quarc tasks list --tasks {cfg.tasks})")
        raise QuarcError(f"no task of {ts.source} matches the selection")
    return ts, tasks


def episode_keys(cfg: EvalConfig, tasks) -> list[EpisodeKey]:
    return results.episode_keys(cfg.planners, tasks, cfg.seeds)


def expected_rows(cfg: EvalConfig, keys) -> dict[EpisodeKey, str | None]:
    """:func:`quarc.eval.results.expected_rows` of the run: each key -> the model name its row carries."""
    return results.expected_rows(keys, lambda p: model_name(cfg, p))


def run_episodes(cfg: EvalConfig) -> dict[EpisodeKey, str | None]:
    """:func:`expected_rows` of the run ``cfg`` describes (its task source is read again)."""
    _, tasks = select_tasks(cfg)
    return expected_rows(cfg, episode_keys(cfg, tasks))


def model_name(cfg: EvalConfig, planner_name: str) -> str | None:
    """The model a planner of this run talks to: recorded on every row (None: a model-free planner)."""
    try:
        return cfg.model if needs_model(planner_name) else None
    except QuarcError:
        return None
