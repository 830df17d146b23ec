"""What each waypoint :class:`~quarc.skills.path.Event` does in the simulation: a handler table.

Events concern the bowl the running path works on (``memory.target``) where they need one; an
event that needs a bowl while the path has none does nothing. The lift started by ``PRESS`` is
raised by :meth:`Events.raise_lift` at every tick.
"""

from __future__ import annotations

from quarc.sim import food as F
from quarc.sim.food import TofuPiece
from quarc.sim.holder import stored_spoon_pose
from quarc.sim.physics import Sim
from quarc.skills.path import Event
from quarc.skills.start_dumbwaiter import LIFT_TIME
from quarc.robot.memory import StateView


class Events:
    def __init__(self, sim: Sim, view: StateView, tofu: TofuPiece):
        self.sim, self.view, self.tofu = sim, view, tofu
        self.h, self.cfg = sim.scene.handles, sim.cfg
        self.reset()

    def reset(self) -> None:
        self.lift_t0: float | None = None  # when the call button was pressed

    def __call__(self, event: Event) -> None:
        getattr(self, _HANDLERS[Event(event)])()

    # -- the spoon, bowls and the door in the hand ------------------------------------------------------
    def _attach_spoon(self) -> None:
        self.sim.attach_spoon()

    def _stow_spoon(self) -> None:
        pos, quat = stored_spoon_pose(self.cfg)
        self.sim.stow_spoon(pos, quat)

    def _attach_bowl(self) -> None:
        m, k, h = self.view.memory, self.view.memory.target, self.h
        if k is None:
            return
        self.sim.weld_current(h.bowls[k].weld, h.hand_body, h.bowls[k].body)
        m.carried.add(k)
        m.note_carried_balls(self.view.containers())

    def _release_bowl(self) -> None:
        m, k = self.view.memory, self.view.memory.target
        if k is None:
            return
        self.sim.release(self.h.bowls[k].weld)
        m.carried.discard(k)
        m.note_carried_balls(self.view.containers())

    def _attach_door(self) -> None:
        h = self.h
        self.sim.weld_current(h.weld_door_hand, h.hand_body, h.door_body)

    def _release_door(self) -> None:
        self.sim.release(self.h.weld_door_hand)

    # -- food -------------------------------------------------------------------------------------------
    def _capture(self) -> None:
        k = self.view.memory.target
        if k is None:
            return
        if self.h.bowls[k].tofu:
            self.tofu.to_spoon(self.h.bowls[k].color)
        else:
            self.sim.balls.capture(k)

    def _pour(self) -> None:
        sim, ledger = self.sim, self.view.memory.ledger
        sim.balls.pour()
        if self.tofu.on_spoon():
            tp, R = sim.tray_frame()
            under = F.bowl_under(sim, tp)
            if under is not None:
                self.tofu.to_bowl(under)
            else:
                self.tofu.to_table(tp[:2])
                ledger.tofu_spills.append((ledger.next(), *ledger.context))

    def _contact_rim(self) -> None:
        k, ledger = self.view.memory.target, self.view.memory.ledger
        if k is None:
            return
        if self.h.bowls[k].tofu:
            ledger.tofu_spills.append((ledger.next(), *ledger.context))
        else:
            F.flick(self.sim, k, self.view.containers())

    # -- the dumbwaiter ---------------------------------------------------------------------------------
    def _press(self) -> None:
        if self.lift_t0 is None:
            self.lift_t0 = self.sim.sim_time

    def raise_lift(self) -> None:
        """The lift's travel since the button was pressed (smooth, ``LIFT_TIME`` long)."""
        if self.lift_t0 is None:
            return
        sim = self.sim
        f = min(1.0, (sim.sim_time - self.lift_t0) / LIFT_TIME)
        sim.d.ctrl[self.h.lift_act] = self.cfg.lift_travel * f * f * (3 - 2 * f)
        if f < 1.0:
            sim.wake(self.h.lift_body)


#: The method that handles each event (by name: bound methods kept on the instance would make a
#: reference cycle, and a closed world would wait for the garbage collector to be freed).
_HANDLERS = {
    Event.ATTACH_SPOON: "_attach_spoon", Event.STOW_SPOON: "_stow_spoon",
    Event.ATTACH_BOWL: "_attach_bowl", Event.RELEASE_BOWL: "_release_bowl",
    Event.ATTACH_DOOR: "_attach_door", Event.RELEASE_DOOR: "_release_door",
    Event.CAPTURE: "_capture", Event.POUR: "_pour", Event.DUMP: "_pour",
    Event.CONTACT_RIM: "_contact_rim", Event.PRESS: "_press",
}
