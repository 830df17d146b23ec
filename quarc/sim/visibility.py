"""How much of each bowl's food the camera sees: the pixels of a segmentation rendering of the
scene (:meth:`quarc.sim.render.Renderer.segment`) that show a ball of that bowl, and those that
show the bowl's own floor and walls.

A bowl's *fill* is the share of its visible inside that food covers, ``food / (food + floor)``:
1.0 when no floor shows between the balls, lower as the floor shows. It is a ratio of pixels of
one bowl, so it does not grow with a bowl's size in the image (a bowl near the camera covers
more pixels than one far away, full or not); ``food`` alone does. ``docs/WORLD.md`` ("What the
camera shows of an amount") gives the figures measured and the margin the task checks use.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from quarc.sim._mj import mujoco as _mujoco

mujoco = _mujoco()


@dataclass(frozen=True)
class BowlPixels:
    """The pixels of one bowl in one image: its food (balls that started in it), its floor (the
    top of its base) and its walls."""

    food: int
    floor: int
    wall: int

    @property
    def fill(self) -> float | None:
        """The share of the bowl's visible inside covered by food (None: nothing of it is seen)."""
        seen = self.food + self.floor
        return self.food / seen if seen else None

    def to_dict(self) -> dict:
        return {"food": self.food, "floor": self.floor, "wall": self.wall,
                "fill": None if self.fill is None else round(self.fill, 4)}


def _name_ids(model, prefix: str) -> dict[int, str]:
    out = {}
    for g in range(model.ngeom):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or ""
        if name.startswith(prefix):
            out[g] = name
    return out


def bowl_pixels(seg: np.ndarray, owner: np.ndarray, model, drawn, bowls, ball_origin) -> dict[str, BowlPixels]:
    """Per bowl colour, its :class:`BowlPixels` in the segmentation ``(seg, owner)`` of a frame
    (:meth:`~quarc.sim.render.Renderer.segment`); ``model``/``drawn``: the scene's model and
    ``fast`` mode's drawn model (None in ``full``), ``ball_origin``: the bowl each ball started in."""
    n = len(owner)
    counts = np.bincount(seg[seg >= 0].ravel(), minlength=n) if n else np.zeros(0, dtype=np.int64)
    ball_model = drawn if drawn is not None else model
    ball_tag = 1 if drawn is not None else 0
    ball_of = {g: int(name[5:]) for g, name in _name_ids(ball_model, "ball_").items() if name[5:].isdigit()}
    parts = {}
    for color in bowls:
        prefix = f"bowl_{color}_"
        for g, name in _name_ids(model, prefix).items():
            part = name[len(prefix):]
            parts[(0, g)] = (color, "floor" if part == "base" else "wall" if part.startswith("wall") else None)
    for g, i in ball_of.items():
        if i < len(ball_origin):
            parts[(ball_tag, g)] = (ball_origin[i], "food")
    out = {c: {"food": 0, "floor": 0, "wall": 0} for c in bowls}
    for k in range(n):
        if not counts[k]:
            continue
        who = parts.get((int(owner[k, 0]), int(owner[k, 1])))
        if who and who[1] and who[0] in out:
            out[who[0]][who[1]] += int(counts[k])
    return {c: BowlPixels(**v) for c, v in out.items()}
