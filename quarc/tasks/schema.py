"""The schemas of the two task file formats: QuARC v1 YAML and the project's JSON suite.

Each task is validated on its own (a bad task is an invalid task with the reason; the others are
read): unknown keys are refused with "did you mean", types must be the file's own (``"false"``
is not a boolean, ``"1400"`` not an amount), numbers must be finite and in the scene's range
(:mod:`quarc.tasks.limits`: bowls stand on the table, amounts from 0 to a bowl's fill).
Repairs of the published v1 quirks (placeholder steps, colour typos, ``[min, max]`` positions,
tofu bowls that list toppings) are the readers' business and are reported as notes; the schema
only decides what is well-formed.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import AfterValidator, Field, StringConstraints, model_validator

from quarc.strict import Strict
from quarc.tasks.colors import colorcode_problem
from quarc.tasks.model import CONSTRAINTS
from quarc.tasks.limits import (BOWL_X, BOWL_Y, MAX_AMOUNT, MAX_ID, MAX_ANSWER_STEPS, MAX_BOWLS, MAX_TEXT, num, off_table,
                                range_text)

FORMAT = "quarc-tasks/1"

Text = Annotated[str, StringConstraints(max_length=MAX_TEXT)]
NonEmptyText = Annotated[str, StringConstraints(min_length=1, max_length=MAX_TEXT)]
Amount = Annotated[int, Field(ge=0, le=MAX_AMOUNT)]
Answer = Annotated[list[Text], Field(max_length=MAX_ANSWER_STEPS)]


def _colorcode(code: str) -> str:
    why = colorcode_problem(code)
    if why:
        raise ValueError(why)
    return code


def _bowl_code(color: str, code: str | None) -> None:
    why = colorcode_problem(code, bowl=color) if code is not None else None
    if why:
        raise ValueError(f"bowl {color!r}: colorcode: {why}")


#: How a bowl or a topping is drawn: a colour name the renderer knows, or ``#rrggbb``.
ColorCode = Annotated[str, StringConstraints(max_length=MAX_TEXT), AfterValidator(_colorcode)]
Coord = float | Annotated[list[float], Field(min_length=2, max_length=2)]
Strings = Annotated[list[Text], Field(max_length=MAX_BOWLS)] | Text
Constraint = Literal[CONSTRAINTS]  # type: ignore[valid-type]
#: The scene has one tool: a task that asks for another would run with the spoon without a word.
Tools = Annotated[list[Literal["spoon"]], Field(min_length=1, max_length=1)]


def _range_problem(name: str, value, lo: float, hi: float) -> str | None:
    values = value if isinstance(value, list) else [value]
    bad = [v for v in values if not lo <= v <= hi]
    if not bad:
        return None
    return (f"{name}={num(bad[0])} does not put the bowl on the table (a bowl's centre must lie within "
            f"{range_text(name, lo, hi)})")


# --- QuARC v1 -------------------------------------------------------------------------------
class V1Food(Strict):
    type: Text | None = None  # "ball"; "None" (the string) or null: the bowl holds tofu pudding
    foodname: Strings = []
    colorcode: Strings = []
    amount: Amount = 0
    position: Annotated[list[int], Field(min_length=2, max_length=2)] | None = None  # pile cell; always centred

    @model_validator(mode="after")
    def _codes(self):
        for code in [self.colorcode] if isinstance(self.colorcode, str) else self.colorcode:
            why = colorcode_problem(code)
            if why:
                raise ValueError(f"colorcode: {why}")
        return self


class V1Container(Strict):
    x: Coord
    y: Coord
    type: Text = "bowl"
    color: NonEmptyText
    colorcode: Text | None = None  # checked with the bowl's colour at hand (the suggestion)
    food: V1Food | None = None

    @model_validator(mode="after")
    def _on_table(self):
        _bowl_code(self.color, self.colorcode)
        for name, value, (lo, hi) in (("x", self.x, BOWL_X), ("y", self.y, BOWL_Y)):
            why = _range_problem(name, value, lo, hi)
            if why:
                raise ValueError(f"bowl {self.color!r}: {why}")
        return self


class V1Task(Strict):
    instruction: Text
    answer: Answer
    tool: Tools | None = None
    containers: Annotated[list[V1Container], Field(max_length=MAX_BOWLS)] = []


# --- the project's suite format -------------------------------------------------------------
class SuiteTopping(Strict):
    name: NonEmptyText
    colorcode: ColorCode = "grey"
    amount: Amount


class SuiteBowl(Strict):
    color: NonEmptyText
    colorcode: Text | None = None  # checked with the bowl's colour at hand (the suggestion)
    x: float
    y: float
    tofu: bool = False
    toppings: Annotated[list[SuiteTopping], Field(max_length=MAX_BOWLS)] = []

    @model_validator(mode="after")
    def _consistent(self):
        _bowl_code(self.color, self.colorcode)
        why = off_table(self.x, self.y)
        if why:
            raise ValueError(f"bowl {self.color!r}: {why}")
        if self.tofu and self.toppings:
            raise ValueError(f"bowl {self.color!r} holds tofu pudding and also lists toppings; "
                             "a tofu bowl holds nothing else")
        names = [t.name for t in self.toppings]
        if len(set(names)) != len(names):
            raise ValueError(f"bowl {self.color!r} lists the same topping twice")
        if sum(t.amount for t in self.toppings) > MAX_AMOUNT:
            raise ValueError(f"bowl {self.color!r} holds more than {MAX_AMOUNT} balls in all")
        return self


class SuiteTask(Strict):
    id: Annotated[str, StringConstraints(min_length=1, max_length=MAX_ID)]
    category: Text | None = None
    instruction: Text
    answer: Answer
    bowls: Annotated[list[SuiteBowl], Field(max_length=MAX_BOWLS)] = []
    tool: Tools | None = None
    #: The constraints the task combines (the ``quarc-plus`` tier); absent in the ``quarc`` suite.
    constraints: Annotated[list[Constraint], Field(min_length=1, max_length=len(CONSTRAINTS))] | None = None

    @model_validator(mode="after")
    def _distinct(self):
        if self.constraints and len(set(self.constraints)) != len(self.constraints):
            raise ValueError("a constraint is listed twice")
        return self


class GeneratorInfo(Strict):
    seed: int
    per_category: Annotated[int, Field(ge=1)]
    quarc: Text
    tier: Literal["quarc", "plus"] | None = None  # absent: the ``quarc`` tier


class Knowledge(Strict):
    """Facts of the scene a suite states for the planner, one sentence each (the facts the image
    cannot show: :data:`quarc.world.perceptible.FACTS`); a planner told them (planner option
    ``knowledge``) adds them to its prompt's "Additional knowledge"."""

    staging: NonEmptyText | None = None
    door: NonEmptyText | None = None
    camera: NonEmptyText | None = None

    def items(self) -> tuple[tuple[str, str], ...]:
        return tuple((k, v) for k, v in (("staging", self.staging), ("door", self.door), ("camera", self.camera)) if v)


class SuiteDoc(Strict):
    """The document; its tasks are validated one by one (:class:`SuiteTask`)."""

    format: Text = FORMAT
    name: Text | None = None
    version: Annotated[int, Field(ge=1)] | None = None
    generator: GeneratorInfo | None = None
    knowledge: Knowledge | None = None
    tasks: list[Any]
