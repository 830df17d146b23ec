"""The ranges a task's numbers must lie in for the scene to hold them (metres, balls).

The table top spans x 0.12-0.94 m and y -0.55-0.466 m in the world frame (robot base at the
origin; the MuJoCo scene builds the same table, ``quarc.sim.config.SceneConfig``); a bowl
(radius 0.07 m) stands on it when its centre is at least one radius inside the edge, and two
bowls cannot share a spot (centres at least two radii apart). Amounts are numbers of topping
balls: 1600 is a full bowl (133 balls in the simulation); 2000 is the most the QuARC v1 files
put in a bowl, and the most a bowl is filled with here.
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
#: The longest text read as one skill: the longest skill name is 24 characters; loose spellings
#: ("**Move to the white bowl.**") stay well inside. Longer text names no skill and is not
#: matched (fuzzy matching costs time and memory in the product of the lengths).
MAX_SKILL_CHARS = 100


def bowl_x_range() -> tuple[float, float]:
    return TABLE_X[0] + BOWL_RADIUS, TABLE_X[1] - BOWL_RADIUS


def bowl_y_range() -> tuple[float, float]:
    return TABLE_Y[0] + BOWL_RADIUS, TABLE_Y[1] - BOWL_RADIUS


def off_table(x: float, y: float) -> str | None:
    """Why a bowl centred at (x, y) does not stand on the table, or None when it does."""
    (x0, x1), (y0, y1) = bowl_x_range(), bowl_y_range()
    if x0 <= x <= x1 and y0 <= y <= y1:
        return None
    return (f"at x={x:.3f}, y={y:.3f} it does not stand on the table (a bowl's centre must lie within "
            f"x {x0:.2f}..{x1:.2f} m and y {y0:.2f}..{y1:.2f} m)")
