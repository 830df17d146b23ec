"""Tasks: the schema, the QuARC v1 reader, the built-in suite and its generator."""

from quarc.tasks.model import Bowl, Category, InvalidTask, Task, TaskSet, Topping


def load_tasks(src, seed: int = 0) -> TaskSet:
    """Read a suite name (``quarc``), a task file or a folder of task files."""
    from quarc.tasks.sources import load_tasks as _load

    return _load(src, seed)


__all__ = ["Bowl", "Category", "InvalidTask", "Task", "TaskSet", "Topping", "load_tasks"]
