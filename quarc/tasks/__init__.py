"""Tasks: the schema, the QuARC v1 reader, the suite format and the built-in suite.

``load_tasks(src, seed=0)`` reads a suite name (``quarc``), a task file or a folder of task files.
"""

from quarc.tasks.model import Bowl, Category, InvalidTask, Task, TaskSet, Topping
from quarc.tasks.sources import load_tasks

__all__ = ["Bowl", "Category", "InvalidTask", "Task", "TaskSet", "Topping", "load_tasks"]
