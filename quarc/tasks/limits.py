"""The ranges a task's numbers must lie in for the scene to hold them (metres, balls): the one
source of these limits. The schemas check them, their messages print them from here, and
README states the same numbers (``tests/test_limits.py`` reads README and compares).

The table top spans x 0.12-0.94 m and y -0.55-0.466 m in the world frame (robot base at the
origin; the MuJoCo scene builds the same table, ``quarc.sim.config.SceneConfig``); a bowl
(radius 0.07 m) stands on it when its centre is at least one radius inside the edge, and two
bowls cannot share a spot (centres at least two radii apart). Amounts are numbers of topping
balls: 1600 is a full bowl (133 balls in the simulation); 2000 is the most the QuARC v1 files
put in a bowl, and the most a bowl is filled with here.

The bounds are decimal numbers rounded to the micrometre (``0.94 - 0.07`` is 0.8699999999999999
in binary floating point; the bound is 0.87, the number a message and README print), and a value
is compared with them as the file writes it: ``x: 0.87`` is on the table, ``x: 0.8700001`` is not.
"""

from __future__ import annotations

TABLE_X = (0.12, 0.94)
TABLE_Y = (-0.55, 0.466)
BOWL_RADIUS = 0.07
MAX_AMOUNT = 2000
#: Bounds on the size of a task, so that a corrupt file cannot ask for unbounded work.
MAX_BOWLS = 12
MAX_ANSWER_STEPS = 200
MAX_TEXT = 2000  # characters of an instruction, a name or a step of an answer
MAX_ID = 200  # characters of a task id (a result row and a plan line hold it too)
#: The longest text read as one skill: the longest skill name is 24 characters; loose spellings
#: ("**Move to the white bowl.**") stay well inside. Longer text names no skill and is not
#: matched (fuzzy matching costs time and memory in the product of the lengths).
MAX_SKILL_CHARS = 100

_DECIMALS = 6  # the bounds are exact to the micrometre


def _exact(v: float) -> float:
    return round(v, _DECIMALS)


#: The centre of a bowl standing on the table: the table less a bowl's radius on each side.
BOWL_X = (_exact(TABLE_X[0] + BOWL_RADIUS), _exact(TABLE_X[1] - BOWL_RADIUS))  # (0.19, 0.87)
BOWL_Y = (_exact(TABLE_Y[0] + BOWL_RADIUS), _exact(TABLE_Y[1] - BOWL_RADIUS))  # (-0.48, 0.396)
#: Two bowls overlap when their centres are closer than this.
MIN_BOWL_GAP = _exact(2 * BOWL_RADIUS)  # 0.14


def num(v: float) -> str:
    """A number as a message prints it: the shortest text that reads back as the same number
    (``0.87``, ``0.396``, ``-0.48``, ``2000``); what is printed is what is checked."""
    return repr(float(v)).removesuffix(".0") if float(v) == v else repr(v)


def bowl_x_range() -> tuple[float, float]:
    return BOWL_X


def bowl_y_range() -> tuple[float, float]:
    return BOWL_Y


def range_text(name: str, lo: float, hi: float) -> str:
    return f"{name} {num(lo)}..{num(hi)} m"


def off_table(x: float, y: float) -> str | None:
    """Why a bowl centred at (x, y) does not stand on the table, or None when it does."""
    (x0, x1), (y0, y1) = BOWL_X, BOWL_Y
    if x0 <= x <= x1 and y0 <= y <= y1:
        return None
    return (f"at x={num(x)}, y={num(y)} it does not stand on the table (a bowl's centre must lie within "
            f"{range_text('x', x0, x1)} and {range_text('y', y0, y1)})")


def overlap(d: float) -> bool:
    """Whether bowls whose centres are ``d`` metres apart overlap (``d`` is compared at the
    bounds' precision: two centres 0.14 m apart as written do not overlap)."""
    return _exact(d) < MIN_BOWL_GAP
