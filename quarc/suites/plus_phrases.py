"""Spatial phrases of the compositional tier: which look-alike bowl a phrase picks out, and the
runner-up a careless reading would take instead.

A phrase names one bowl among *candidates* (bowls of the same kind, so that the food does not
tell them apart): a superlative ("the bowl of taro balls closest to the dumbwaiter"), an ordinal
("the second bowl of tofu pudding from the robot's left", among three or more) or a betweenness ("the
bowl of taro balls between the red and the white bowl", the two anchors being other bowls). A
phrase is kept only when it is clear: the chosen bowl beats the runner-up by a margin, in the
initial layout and in every layout the reference passes through (bowls pulled to the middle).

Sides and distances are the robot's ("the robot's left", "closest to the robot"): the camera
faces the robot, so "your left" would leave open whether the image's left is meant. Version 1 of
the tier said "your left", "closest to you" (docs/WORLD.md, "Spatial phrases and their margins").
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from quarc.world.layout import Layout

Pos = dict[str, tuple[float, float]]  # bowl colour -> (x, y)

#: How much the chosen bowl must beat the runner-up by (metres of the phrase's measure).
SUPERLATIVE_GAP = 0.10
ORDINAL_GAP = 0.07
BETWEEN_NEAR = 0.06  # the chosen bowl's centre from the line between the anchors
BETWEEN_FAR = 0.14  # every other candidate from it


@dataclass(frozen=True)
class Phrase:
    text: str  # e.g. "the bowl of taro balls closest to the dumbwaiter"
    chosen: str  # colour of the bowl it names
    runner: str  # colour of the look-alike a careless reading takes


def _measures(layout: Layout) -> dict:
    dw = layout.dumbwaiter_xy
    return {
        "closest to the tool holder": lambda p: layout.holder_distance(*p),
        "closest to the dumbwaiter": lambda p: math.hypot(p[0] - dw[0], p[1] - dw[1]),
        "closest to the robot": lambda p: math.hypot(*p),
        "furthest from the robot": lambda p: -math.hypot(*p),
        "furthest to the robot's left": lambda p: -p[1],
        "furthest to the robot's right": lambda p: p[1],
    }


_ORDINALS = {  # "the second <noun> from ..." -> measure ranked ascending
    "from the dumbwaiter": "closest to the dumbwaiter",
    "from the robot's left": "furthest to the robot's left",
    "from the robot's right": "furthest to the robot's right",
}


def distance_to_segment(p, a, c) -> tuple[float, float]:
    """(distance of p from the segment a-c, position along it 0..1)."""
    ax, ay = a
    dx, dy = c[0] - ax, c[1] - ay
    L2 = dx * dx + dy * dy
    t = ((p[0] - ax) * dx + (p[1] - ay) * dy) / L2
    q = (ax + max(0.0, min(1.0, t)) * dx, ay + max(0.0, min(1.0, t)) * dy)
    return math.hypot(p[0] - q[0], p[1] - q[1]), t


def _stable_pick(cands, layouts, f, gap: float, gaps: int, pick):
    """The (chosen, runner-up) that ranking ``cands`` by ``f`` gives in every one of ``layouts``
    (``pick(ranked)``), each of the first ``gaps`` steps of the ranking at least ``gap`` apart;
    None when a layout ranks them too closely or the layouts disagree on the chosen bowl."""
    picks = set()
    for pos in layouts:
        ranked = sorted(cands, key=lambda c: f(pos[c]))
        v = [f(pos[c]) for c in ranked[:gaps + 1]]
        if any(v[k + 1] - v[k] < gap for k in range(gaps)):
            return None
        picks.add(pick(ranked))
    return next(iter(picks)) if len({p[0] for p in picks}) == 1 else None


def _superlatives(noun, cands, layouts, layout) -> list[Phrase]:
    out = []
    for words, f in _measures(layout).items():
        found = _stable_pick(cands, layouts, f, SUPERLATIVE_GAP, 1, lambda r: (r[0], r[1]))
        if found:
            out.append(Phrase(f"the {noun} {words}", *found))
    return out


def _ordinals(noun, cands, layouts, layout) -> list[Phrase]:
    if len(cands) < 3:
        return []
    out = []
    measures = _measures(layout)
    for words, key in _ORDINALS.items():
        found = _stable_pick(cands, layouts, measures[key], ORDINAL_GAP, 2, lambda r: (r[1], r[0]))
        if found:
            out.append(Phrase(f"the second {noun} {words}", *found))
    return out


def _betweens(noun, cands, anchors, layouts) -> list[Phrase]:
    out = []
    for i, a in enumerate(anchors):
        for c in anchors[i + 1:]:
            for chosen in cands:
                good = True
                runner = None
                for pos in layouts:
                    d, t = distance_to_segment(pos[chosen], pos[a], pos[c])
                    if d > BETWEEN_NEAR or not 0.25 <= t <= 0.75:
                        good = False
                        break
                    others = [(distance_to_segment(pos[o], pos[a], pos[c])[0], o) for o in cands if o != chosen]
                    if min(others)[0] < BETWEEN_FAR:
                        good = False
                        break
                    runner = min(others)[1]
                if good and runner:
                    out.append(Phrase(f"the {noun} between the {a} and the {c} bowl", chosen, runner))
    return out


def phrases(noun: str, cands: list[str], anchors: list[str], layouts: list[Pos], layout: Layout) -> list[Phrase]:
    """Every clear phrase naming one of ``cands`` (colours of look-alike bowls, called ``noun``)
    in all of ``layouts``; ``anchors``: the other bowls, which a betweenness may name."""
    if len(cands) < 2:
        return []
    return (_superlatives(noun, cands, layouts, layout) + _ordinals(noun, cands, layouts, layout)
            + _betweens(noun, cands, anchors, layouts))
