"""The trial phase machine.

``waiting → moving → in_lane[0] → in_lane[1] … → cleared``; ``collision``,
``timeout`` and ``aborted`` end a trial from any phase.
"""

from __future__ import annotations

from typing import Literal, get_args

from bikesim.errors import BikesimError
from bikesim.sim.events import EventLog, TrialEvent

Outcome = Literal["cleared", "collision", "timeout", "aborted"]
OUTCOMES: tuple[Outcome, ...] = get_args(Outcome)


MARKER_KINDS = frozenset({"gap_presented", "decision", "start_moving", "lane_entry", "lane_exit",
                          "collision", "link_failsafe", "operator"})
"""The kinds of trial event the lab's other instruments are told of as they happen (the
LSL markers of :mod:`bikesim.hil.lab`, and the view's sync patch flips on them)."""


def marker_name(event: TrialEvent) -> str | None:
    """The marker ``event`` makes, None when it makes none: ``trial_end`` for the phase change
    that ends the trial (its outcome, ``cleared``, ``collision``, ``timeout`` or ``aborted``,
    in its details), the event's kind for one of :data:`MARKER_KINDS` (``operator``: what
    the operator did)."""
    if event.kind == "phase":
        return "trial_end" if event.data.get("phase") in OUTCOMES else None
    return event.kind if event.kind in MARKER_KINDS else None


class PhaseError(BikesimError):
    """A transition the phase machine does not allow."""


def lane_phase(index: int) -> str:
    return f"in_lane[{index}]"


class PhaseMachine:
    """Current phase of one trial; every change is recorded as a ``phase`` event."""

    def __init__(self, events: EventLog, lane_count: int) -> None:
        self._events = events
        self._lane_count = lane_count
        self.phase = "waiting"
        self.outcome: Outcome | None = None
        self.reason = ""
        self.end_stamp_ns: int | None = None
        self.terminal = False
        """True once the trial has an outcome (a plain attribute: the master reads it every tick)."""

    def _allowed_next(self) -> set[str]:
        if self.phase == "waiting":
            return {"moving"}
        if self.phase == "moving":
            return {lane_phase(0)}
        for index in range(self._lane_count - 1):
            if self.phase == lane_phase(index):
                return {lane_phase(index + 1)}
        return set()

    def advance(self, phase: str, stamp_ns: int) -> None:
        """Move to the next non-terminal phase."""
        if self.terminal:
            raise PhaseError(f"trial already ended as {self.outcome}; cannot enter {phase}")
        if phase not in self._allowed_next():
            raise PhaseError(f"cannot go from {self.phase} to {phase}")
        self._events.record("phase", stamp_ns, previous=self.phase, phase=phase)
        self.phase = phase

    def end(self, outcome: Outcome, stamp_ns: int, reason: str = "") -> None:
        """End the trial. ``cleared`` is only allowed from the last lane."""
        if self.terminal:
            raise PhaseError(f"trial already ended as {self.outcome}; cannot end as {outcome}")
        if outcome == "cleared" and self.phase != lane_phase(self._lane_count - 1):
            raise PhaseError(f"cannot clear the road from phase {self.phase}")
        details = {"reason": reason} if reason else {}
        self._events.record("phase", stamp_ns, previous=self.phase, phase=outcome, **details)
        self.phase = outcome
        self.outcome = outcome
        self.reason = reason
        self.end_stamp_ns = stamp_ns
        self.terminal = True
