"""Jittered layouts of a built-in task (``quarc eval --jitter N``): every bowl moved a little,
within the region its constraint gives it, and the task re-verified.

Each bowl is moved by a seeded random offset of at most :data:`RADIUS` (drawn again, a few times,
until it keeps the bowl's own rules below; else the bowl stays where it is), and a layout that
breaks a rule of two or more bowls is drawn again; after every :data:`TRIES_PER_RADIUS` failed
layouts the radius shrinks by a third. A layout is kept only when, against the task's own layout:

- every bowl stands on the table, and two bowls are no closer than the generators place them
  (:data:`quarc.suites.generator.MIN_GAP`, 0.20 m between centres, or as close as they already
  were) less :data:`PACK_SLACK` (so at least 0.18 m: bowls of radius 0.07 m never touch);
- every bowl keeps its side of every boundary the constraints are made of, with a margin of
  :data:`MARGIN` (or the margin it had): in or out of each skill's reach, blocking the tool holder
  or not, in the door's sweep or not, on the staging spot or not, and a bowl the reference pulls or
  lifts stays far enough from the base for the arm to take it. So a far bowl stays out of scooping reach, a blocker keeps blocking the
  holder or the door, a bowl clear of them stays clear;
- the look-alike bowls (the same food) keep every clear step of their order by every measure a
  spatial phrase uses (distance to the holder, the dumbwaiter, the robot, the table's centre,
  every other bowl; left to right, near to far): where two neighbours were at least
  :data:`RANK_GAP` or ``ORDINAL_GAP`` apart (the gaps the generators name a bowl by), they stay at
  least that far apart; a look-alike between two other bowls stays between them and
  the others stay far from that line (the betweenness test of :mod:`quarc.suites.plus_phrases`);
  in the task's layout and in the layout after the reference's pulls. So the phrase still names
  the bowl it named;
- the task's checks hold (:func:`quarc.suites.variant_checks.check_variant`): the same goal and
  constraints (:func:`quarc.world.constraints.posed`, and the tags of a ``quarc-plus`` task), the
  reference succeeds in the symbolic world, every typical mistake fails.

Layout 0 is the task's own; layouts are the same for the same task, number and seed.
"""

from __future__ import annotations

import math
import random
from dataclasses import replace

from quarc.suites.generator import MIN_GAP
from quarc.suites.paraphrase import generator_tier
from quarc.suites.plus_phrases import BETWEEN_FAR, BETWEEN_NEAR, ORDINAL_GAP, distance_to_segment
from quarc.suites.variant_checks import check_variant, plan_of, typical_mistakes
from quarc.suites.verify import MIN_HANDLED_RADIUS
from quarc.errors import QuarcError
from quarc.tasks import skills as S
from quarc.tasks.limits import off_table
from quarc.tasks.model import Bowl, Task
from quarc.tasks.variants import MAX_VARIANTS
from quarc.world.layout import DEFAULT_LAYOUT, Layout

RADIUS = 0.03  # metres: the largest move of a bowl
MARGIN = 0.015  # metres a bowl keeps from a boundary it was at least this far from
PACK_SLACK = 0.02  # metres two bowls may come closer than the generators' spacing (never closer than 0.18 m)
RANK_GAP = 0.10  # metres between look-alikes a superlative tells apart (the generators' gap)
TRIES_PER_RADIUS = 80
RADII = 4  # radius, 2/3, 4/9, 8/27 of it

_SKILLS = (S.SCOOP, S.DROP_FOOD, S.MOVE_TO_BOWL, S.PULL_BOWL_CLOSER, S.PUT_BOWL_INTO_DUMBWAITER, S.STIR)


def _boundaries(b: Bowl, lay: Layout, handled: bool) -> list[float]:
    """Signed distances of bowl ``b`` from each boundary a constraint is made of (the sign is the
    side it is on); ``handled``: the reference pulls or lifts it (the arm's lower bound counts)."""
    r = math.hypot(b.x, b.y)
    out = []
    for skill in _SKILLS:
        lo, hi = lay.reach_of(skill)
        out += [r - lo, hi - r]
    return out + [lay.holder_distance(b.x, b.y) - lay.holder_block_radius, lay.door_clearance(b.x, b.y),
                  lay.staging_distance(b.x, b.y) - lay.staging_clearance] + ([r - MIN_HANDLED_RADIUS] if handled else [])


def _keeps_sides(old: float, new: float) -> bool:
    return (old >= 0) == (new >= 0) and abs(new) >= min(abs(old), MARGIN)


def _measures(lay: Layout, pos: dict) -> list:
    dw = lay.dumbwaiter_xy
    ms = [lambda p: lay.holder_distance(*p), lambda p: math.hypot(p[0] - dw[0], p[1] - dw[1]),
          lambda p: math.hypot(*p), lambda p: math.hypot(p[0] - 0.50, p[1]), lambda p: p[0], lambda p: p[1]]
    return ms + [(lambda q: (lambda p: math.hypot(p[0] - q[0], p[1] - q[1])))(q) for q in pos.values()]


def _move(b: Bowl, handled: bool, radius: float, rng: random.Random, lay: Layout, tries: int = 12) -> Bowl:
    """``b`` moved by a random offset of at most ``radius`` that keeps it on the table and on its
    side of every boundary (:func:`_boundaries`); ``b`` itself when no draw of ``tries`` does."""
    was = _boundaries(b, lay, handled)
    for _ in range(tries):
        r, a = radius * math.sqrt(rng.random()), rng.uniform(0.0, 2.0 * math.pi)
        m = replace(b, x=round(b.x + r * math.cos(a), 3), y=round(b.y + r * math.sin(a), 3))
        if not off_table(m.x, m.y) and all(_keeps_sides(o, n) for o, n in zip(was, _boundaries(m, lay, handled))):
            return m
    return b


def _orders_kept(cands, pos: dict, ref: dict, f, f_ref) -> bool:
    """Whether ranking ``cands`` by ``f`` keeps every clear step of their ranking by ``f_ref`` in
    ``ref``: where two neighbours were at least :data:`RANK_GAP` (the superlatives' gap) or
    ``ORDINAL_GAP`` (the ordinals') apart, everything ranked before stays at least that gap before
    everything ranked after. Closer neighbours name nothing and may swap."""
    ranked = sorted(cands, key=lambda c: f_ref(ref[c]))
    old = [f_ref(ref[c]) for c in ranked]
    new = [f(pos[c]) for c in ranked]
    for k in range(len(ranked) - 1):
        gap = old[k + 1] - old[k]
        need = max((g for g in (ORDINAL_GAP, RANK_GAP) if gap >= g), default=None)
        if need is not None and min(new[k + 1:]) - max(new[:k + 1]) < need - 1e-9:
            return False
    return True


def _between_kept(cands, others, pos: dict, ref: dict) -> bool:
    """Whether every look-alike that lay between two other bowls still does, with every other
    look-alike still far from the line between them (:mod:`quarc.suites.plus_phrases`)."""
    def near(p, a, c):
        d, t = distance_to_segment(p, a, c)
        return d <= BETWEEN_NEAR and 0.25 <= t <= 0.75

    for i, a in enumerate(others):
        for c in others[i + 1:]:
            for m in cands:
                if not near(ref[m], ref[a], ref[c]):
                    continue
                if not near(pos[m], pos[a], pos[c]):
                    return False
                for o in cands:
                    if o != m and (distance_to_segment(ref[o], ref[a], ref[c])[0] >= BETWEEN_FAR) != \
                            (distance_to_segment(pos[o], pos[a], pos[c])[0] >= BETWEEN_FAR):
                        return False
    return True


def _same_spatial(task: Task, new: dict, old: dict, lay: Layout) -> bool:
    """Whether every spatial phrase that could name a look-alike in ``old`` names the same one in ``new``."""
    groups: dict[str, list[str]] = {}
    for b in task.bowls:
        groups.setdefault(b.food_label, []).append(b.color)
    for cands in groups.values():
        if len(cands) < 2:
            continue
        for f, f_ref in zip(_measures(lay, new), _measures(lay, old)):
            if not _orders_kept(cands, new, old, f, f_ref):
                return False
        if not _between_kept(cands, [c for c in old if c not in cands], new, old):
            return False
    return True


def _after_pulls(task: Task, pos: dict, lay: Layout) -> dict:
    plan = plan_of(task)
    after = dict(pos)
    for b in (plan.door_pull, plan.pull):
        if b is not None:
            after[b.color] = lay.staging_xy
    return after


def _acceptable(task: Task, bowls: tuple[Bowl, ...], lay: Layout) -> bool:
    for b in bowls:
        if off_table(b.x, b.y):
            return False
    old = {b.color: (b.x, b.y) for b in task.bowls}
    for i, b in enumerate(bowls):
        for c in bowls[i + 1:]:
            was = math.dist(old[b.color], old[c.color])
            if math.hypot(b.x - c.x, b.y - c.y) < min(MIN_GAP, was) - PACK_SLACK - 1e-9:
                return False
    plan = plan_of(task)
    handled = {x.color for x in (plan.door_pull, plan.pull, plan.removal, plan.send) if x is not None}
    for b_old, b in zip(task.bowls, bowls):
        h = b.color in handled
        if not all(_keeps_sides(o, n) for o, n in zip(_boundaries(b_old, lay, h), _boundaries(b, lay, h))):
            return False
    new = {b.color: (b.x, b.y) for b in bowls}
    variant = replace(task, bowls=bowls)
    return (_same_spatial(task, new, old, lay)
            and _same_spatial(task, _after_pulls(variant, new, lay), _after_pulls(task, old, lay), lay))


def layouts(task: Task, n: int, seed: int = 0, layout: Layout = DEFAULT_LAYOUT) -> list[tuple[Bowl, ...]]:
    """``n`` layouts of ``task``'s bowls: its own, then ``n - 1`` jittered ones (see the module's
    docstring); a :class:`~quarc.errors.QuarcError` with one line when no jittered layout passes."""
    if not 1 <= n <= MAX_VARIANTS:
        raise QuarcError(f"--jitter must be 1..{MAX_VARIANTS}, not {n}")
    generator_tier(task, "--jitter")  # the built-in suites only: their layouts were drawn in regions with margins
    mistakes = typical_mistakes(task)
    plan = plan_of(task)
    handled = {x.color for x in (plan.door_pull, plan.pull, plan.removal, plan.send) if x is not None}
    out = [task.bowls]
    for i in range(1, n):
        rng = random.Random(f"quarc-jitter:{seed}:{task.id}:{i}")
        radius, found = RADIUS, None
        for _ in range(RADII):
            for _ in range(TRIES_PER_RADIUS):
                moved = [_move(b, b.color in handled, radius, rng, layout) for b in task.bowls]
                bowls = tuple(moved)
                if bowls in out or not _acceptable(task, bowls, layout):
                    continue
                if check_variant(task, replace(task, bowls=bowls), mistakes, layout) is None:
                    found = bowls
                    break
            if found:
                break
            radius *= 2.0 / 3.0
        if found is None:
            raise QuarcError(f"--jitter: no jittered layout of {task.id} keeps its constraints and checks")
        out.append(found)
    return out
