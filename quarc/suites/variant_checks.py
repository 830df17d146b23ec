"""The structured spec of a generated task, read back from its reference answer, and the checks
every robustness variant (:mod:`quarc.suites.variants`) must pass.

Both generators write references of one grammar: optional pulls (``move_to_X`` +
``pull_bowl_closer``) and a bowl sent up first, ``grasp_spoon``, the orders (``move_to_src``,
``scoop``, ``move_to_dst``, ``drop_food``, repeated per scoop), ``put_spoon_back``, optionally a
bowl sent up in the dumbwaiter, ``DONE``. :func:`plan_of` reads that back into the tier's
:class:`~quarc.suites.plus_generator.Plan` and checks that the plan writes the very same answer, so
a variant is made from the structure the task was made from, not from its text.

:func:`typical_mistakes` derives from the plan the mistakes the generators check (leaving out a
pull, taking the spoon before sending the blocker up, another source or target bowl, an order
left out, one scoop too few, another bowl sent up or none); those the judge rejects on the task
itself are its typical mistakes, and :func:`check_variant` requires every one to fail on the
variant too, with the reference succeeding, the same goal (scoops, the count the words name,
the bowl sent up) and the same constraints posed (:func:`quarc.world.constraints.posed`).
"""

from __future__ import annotations

from dataclasses import replace

from quarc.suites.plus_generator import Order, Plan
from quarc.suites.verify import handled_too_close, judged
from quarc.errors import QuarcError
from quarc.tasks import skills as S
from quarc.tasks.model import Task
from quarc.world.amounts import budget_problem, order_scoops
from quarc.world.constraints import posed
from quarc.world.goal import goal_for
from quarc.world.layout import DEFAULT_LAYOUT, Layout

_SEND = (S.OPEN_DUMBWAITER, None, S.PUT_BOWL_INTO_DUMBWAITER, S.CLOSE_DUMBWAITER, S.START_DUMBWAITER)


class NotTemplated(QuarcError):
    """A task whose reference does not follow the generators' grammar (a v1 file, a user's task)."""


def _send_at(steps: list[str], i: int) -> str | None:
    seg = steps[i:i + 5]
    if len(seg) == 5 and all(want is None or got == want for got, want in zip(seg, _SEND)):
        return S.move_target(seg[1])
    return None


def plan_of(task: Task) -> Plan:
    """The plan the generator composed ``task``'s reference from; :class:`NotTemplated` when the
    reference is not of the generators' grammar or the plan does not write it back exactly."""
    steps, i = list(task.answer), 0
    pulls: list[tuple[int, str]] = []
    removal = None

    def bowl(color):
        try:
            return task.bowl(color)
        except KeyError:
            raise NotTemplated(f"{task.id}: its reference names a {color} bowl that is not on the table") from None

    while i < len(steps) and steps[i] != S.GRASP_SPOON:
        c = S.move_target(steps[i])
        if c and i + 1 < len(steps) and steps[i + 1] == S.PULL_BOWL_CLOSER:
            pulls.append((1 if removal else 0, c))
            i += 2
        elif removal is None and _send_at(steps, i):
            removal = _send_at(steps, i)
            i += 5
        else:
            raise NotTemplated(f"{task.id}: its reference does not follow the generators' grammar (step {i + 1})")
    i += 1
    orders: list[Order] = []
    while i + 3 < len(steps) and S.move_target(steps[i]) and steps[i + 1] == S.SCOOP and steps[i + 3] == S.DROP_FOOD:
        src, dst = S.move_target(steps[i]), S.move_target(steps[i + 2])
        if orders and (orders[-1].src.color, orders[-1].dst.color) == (src, dst):
            orders[-1].n += 1
        else:
            orders.append(Order(bowl(src), bowl(dst), 1))
        i += 4
    send = None
    if i < len(steps) and steps[i] == S.PUT_SPOON_BACK:
        i += 1
        if _send_at(steps, i):
            send = _send_at(steps, i)
            i += 5
    before = [c for when, c in pulls if when == 0]
    after = [c for when, c in pulls if when == 1]
    if removal:  # Plan.steps: the door's pull, the bowl sent up, the holder's (or far bowl's) pull
        door_pull, pull = (before[0] if before else None), (after[0] if after else None)
    else:
        door_pull, pull = (before[0], before[1]) if len(before) == 2 else (None, before[0] if before else None)
    plan = Plan(door_pull=bowl(door_pull) if door_pull else None, removal=bowl(removal) if removal else None,
                pull=bowl(pull) if pull else None, orders=orders, send=bowl(send) if send else None)
    if not orders or any(not o.src.toppings for o in orders) or plan.steps() != steps:
        raise NotTemplated(f"{task.id}: its reference does not follow the generators' grammar")
    return plan


def _candidates(plan: Plan, task: Task) -> list[list[str]]:
    out: list[list[str]] = []
    if plan.pull:
        out.append(replace(plan, pull=None).steps())
    if plan.door_pull:
        out.append(replace(plan, door_pull=None).steps())
    if plan.removal:
        out += [plan.steps(spoon_first=True), replace(plan, removal=None).steps()]
    for i, o in enumerate(plan.orders):
        rest = plan.orders[:i], plan.orders[i + 1:]
        for b in task.bowls:
            if b is not o.src and b.toppings:
                out.append(replace(plan, orders=[*rest[0], Order(b, o.dst, o.n), *rest[1]]).steps())
            if b is not o.dst and b is not o.src:
                send = b if plan.send is o.dst else plan.send
                out.append(replace(plan, orders=[*rest[0], Order(o.src, b, o.n), *rest[1]], send=send).steps())
        if len(plan.orders) > 1:
            out.append(replace(plan, orders=[*rest[0], *rest[1]]).steps())
        if o.n > 1:
            out.append(replace(plan, orders=[*rest[0], Order(o.src, o.dst, o.n - 1), *rest[1]]).steps())
    if plan.send:
        out.append(replace(plan, send=None).steps())
        out += [replace(plan, send=b).steps() for b in task.bowls if b is not plan.send]
    return out


def typical_mistakes(task: Task, plan: Plan | None = None) -> list[list[str]]:
    """The structural mistakes (see the module's docstring) that the judge rejects on ``task``."""
    plan = plan or plan_of(task)
    seen, out = set(), []
    for m in _candidates(plan, task):
        if tuple(m) not in seen:
            seen.add(tuple(m))
            if not judged(task, m).success:
                out.append(m)
    return out


def _goal_key(task: Task, layout: Layout):
    g = goal_for(task, layout)
    return g.scoops, g.named_count, g.dumbwaiter, g.started, g.uses_door


def check_variant(task: Task, variant: Task, mistakes: list[list[str]], layout: Layout = DEFAULT_LAYOUT) -> str | None:
    """Why ``variant`` does not keep ``task``'s meaning and difficulty, or None when it does."""
    if _goal_key(variant, layout) != _goal_key(task, layout):
        return "its goal differs from the task's"
    if posed(variant, layout) != posed(task, layout):
        return f"it poses {sorted(posed(variant, layout))}, the task {sorted(posed(task, layout))}"
    if task.constraints and posed(variant, layout) != set(task.constraints):
        return "its constraints are not the task's tags"
    ref = judged(variant, variant.answer)
    if not ref.success:
        return f"the reference fails: {'; '.join(ref.reasons)}"
    for m in mistakes:
        if judged(variant, m).success:
            return f"a typical mistake succeeds: {m}"
    problem = budget_problem(variant) or handled_too_close(variant)
    if problem:
        return problem
    g = goal_for(variant, layout)
    if len(g.scoops) > 1:
        for (_s, _d, top), n in g.scoops:
            named = order_scoops(variant.instruction, top)
            if named is not None and named[0] != n:
                return f"the words ask for {named[0]} scoop(s) of {top}, the goal {n}"
    return None


def check_combinations(task: Task, variants: list[Task]) -> None:
    """The variants that pair another phrasing with another layout (``~pXjY``, X and Y >= 1):
    each part was checked with the task's own other part, so each pairing is checked again here;
    a :class:`~quarc.errors.QuarcError` with one line for the first that fails."""
    both = [v for v in variants if v.paraphrase and v.jitter]
    if not both:
        return
    mistakes = typical_mistakes(task)
    for v in both:
        why = check_variant(task, v, mistakes)
        if why is not None:
            raise QuarcError(f"{v.id}: phrasing {v.paraphrase} with layout {v.jitter} does not keep the task "
                             f"({why}); another --variant-seed draws other variants")
