"""The typed task model: a customer's instruction, the table of bowls, and a reference answer.

Units: positions are metres in the world frame (robot base at the origin, +x away from the robot
across the table, +y to the robot's left, towards the dumbwaiter). Amounts are numbers of
topping balls (1600 is a full bowl, 200 a less full one, 20 "only a few").
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field

from quarc.errors import TaskFormatError, UnknownNameError


class Category(enum.Enum):
    """The five QuARC categories; the value is the key used in task ids and files."""

    SEMANTIC = "general_easy"
    QUANTITY = "amount_ambiguity"
    REACHABILITY = "distance"
    RELATIVE = "spatial_relationship"
    COLLISION = "obstacles"

    @property
    def key(self) -> str:
        return self.value

    @property
    def title(self) -> str:
        """The paper's name for the category."""
        return _TITLES[self]

    @property
    def short(self) -> str:
        return _SHORT[self]

    @classmethod
    def parse(cls, text: str) -> "Category":
        """Accept a key (``obstacles``), a short name (``collision``) or the paper's title."""
        t = text.strip().lower().replace("-", "_").replace(" ", "_")
        for c in cls:
            if t in (c.value, c.short, c.title.lower().replace(" ", "_"), c.name.lower()):
                return c
        raise UnknownNameError("category", text, [c.value for c in cls] + [c.short for c in cls])


_TITLES = {
    Category.SEMANTIC: "Semantic Reasoning",
    Category.QUANTITY: "Quantity Estimation",
    Category.REACHABILITY: "Reachability Analysis",
    Category.RELATIVE: "Relative Positioning",
    Category.COLLISION: "Collision Avoidance",
}
_SHORT = {
    Category.SEMANTIC: "semantic",
    Category.QUANTITY: "quantity",
    Category.REACHABILITY: "reachability",
    Category.RELATIVE: "relative",
    Category.COLLISION: "collision",
}

#: The order of the paper's result table.
TABLE_ORDER = (
    Category.SEMANTIC,
    Category.QUANTITY,
    Category.RELATIVE,
    Category.REACHABILITY,
    Category.COLLISION,
)

TOFU = "tofu pudding"

#: The constraints a compositional task (the ``quarc-plus`` tier) combines, in report order: a
#: source bowl out of reach, a bowl blocking the tool holder, a bowl in the dumbwaiter door's
#: sweep, two candidate bowls told apart by their amounts, a bowl named by a spatial phrase among
#: distractors, and two or more orders in one instruction.
CONSTRAINTS = ("reach", "holder", "door", "quantity", "relative", "multi")


@dataclass(frozen=True)
class Topping:
    name: str
    colorcode: str  # a matplotlib colour name, for rendering
    amount: int  # number of balls


@dataclass(frozen=True)
class Bowl:
    """One container on the table. ``tofu`` bowls hold tofu pudding and no toppings."""

    color: str  # the name used in skill names, e.g. "blue" -> move_to_blue_bowl
    colorcode: str  # a matplotlib colour name for the bowl itself
    x: float
    y: float
    tofu: bool = False
    toppings: tuple[Topping, ...] = ()

    @property
    def amount(self) -> int:
        return sum(t.amount for t in self.toppings)

    @property
    def is_empty(self) -> bool:
        return not self.tofu and self.amount == 0

    @property
    def food_label(self) -> str:
        """What an object detector would report: ``kidney beans``, ``tofu pudding`` or ``nothing``."""
        if self.tofu:
            return TOFU
        names = [t.name for t in self.toppings if t.amount > 0]
        return " and ".join(names) if names else "nothing"

    def describe(self) -> str:
        """The paper's object-list entry, e.g. ``white bowl (with kidney beans)``."""
        label = self.food_label
        return f"{self.color} bowl (empty)" if label == "nothing" else f"{self.color} bowl (with {label})"


@dataclass(frozen=True)
class Task:
    """One QuARC configuration. ``answer`` is normalised (see :mod:`quarc.tasks.v1`)."""

    id: str  # "<category_key>/<index>", e.g. "obstacles/19"
    category: Category
    instruction: str
    answer: tuple[str, ...]
    bowls: tuple[Bowl, ...]
    tool: tuple[str, ...] = ("spoon",)
    source: str = ""
    notes: tuple[str, ...] = field(default=(), compare=False)  # normalisations applied on reading
    constraints: tuple[str, ...] = ()  # tags of :data:`CONSTRAINTS`; v1 and ``quarc`` tasks carry none
    #: a robustness variant (``quarc eval --paraphrases K`` / ``--jitter N``, :mod:`quarc.tasks.variants`):
    #: the id of the task it varies, and which phrasing and layout it is (0: the task's own)
    variant_of: str | None = None
    paraphrase: int | None = None
    jitter: int | None = None
    #: facts of the scene its suite states for the planner (``(fact, sentence)`` pairs, the suite
    #: file's ``knowledge``; :mod:`quarc.world.perceptible`); v1 tasks carry none
    knowledge: tuple[tuple[str, str], ...] = ()

    @property
    def index(self) -> str:
        return self.id.split("/", 1)[1] if "/" in self.id else self.id

    @property
    def colors(self) -> tuple[str, ...]:
        return tuple(b.color for b in self.bowls)

    def bowl(self, color: str) -> Bowl:
        for b in self.bowls:
            if b.color == color:
                return b
        raise KeyError(color)

    @property
    def reference_steps(self) -> int:
        return len(self.answer)

    def object_list(self) -> list[str]:
        return [b.describe() for b in self.bowls]


@dataclass(frozen=True)
class InvalidTask:
    """A task (or a whole file) that could not be used, with a reason a person understands."""

    id: str
    error: str
    source: str = ""


@dataclass
class TaskSet:
    """The result of reading a task source: the usable tasks, the invalid ones, and where from."""

    tasks: list[Task]
    invalid: list[InvalidTask]
    source: str
    version: int | str | None = None  # the suite's version when the file names one (the built-in suites do), or
    # the commit of fetched files (quarc-v1)

    def __iter__(self):
        return iter(self.tasks)

    def __len__(self) -> int:
        return len(self.tasks)

    def get(self, task_id: str) -> Task:
        for t in self.tasks:
            if t.id == task_id:
                return t
        for inv in self.invalid:
            if inv.id == task_id:
                raise TaskFormatError(f"task {task_id} is invalid: {inv.error}")
        raise UnknownNameError("task", task_id, [t.id for t in self.tasks])

    def select(self, categories=None, ids=None, limit: int | None = None) -> list[Task]:
        out = list(self.tasks)
        if categories:
            cats = {Category.parse(c) if isinstance(c, str) else c for c in categories}
            out = [t for t in out if t.category in cats]
        if ids:
            for i in ids:  # an id that names no usable task is an error, not an empty selection
                self.get(i)
            wanted = set(ids)
            out = [t for t in out if t.id in wanted]
        if limit is not None:
            out = out[:limit]
        return out
