"""Tasks: the schema, the QuARC v1 reader, the suite format and the built-in suite.

``read_tasks(src, seed=0)`` reads a suite name (``quarc``), a task file or a folder of task files;
it needs no world. :func:`quarc.suites.load_tasks` reads the same and checks every task with the
judge.
"""

from quarc.tasks.model import Bowl, Category, InvalidTask, Task, TaskSet, Topping
from quarc.tasks.sources import read_tasks

__all__ = ["Bowl", "Category", "InvalidTask", "Task", "TaskSet", "Topping", "read_tasks"]
