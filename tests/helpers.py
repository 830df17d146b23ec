"""Small builders for hand-made tasks and states."""

from __future__ import annotations

from quarc.tasks.model import Bowl, Category, Task, Topping


def bowl(color, x, y, topping=None, amount=1600, tofu=False) -> Bowl:
    tops = (Topping(topping, "grey", amount),) if topping else ()
    return Bowl(color, color, x, y, tofu=tofu, toppings=tops)


def task(bowls, answer, instruction="Put a scoop of beans into the bowl with tofu pudding.",
         category=Category.SEMANTIC, tid="general_easy/1") -> Task:
    return Task(tid, category, instruction, tuple(answer), tuple(bowls))
