"""A trial's start rule in real time: the traffic waits until the rider is settled at the
kerb, or until the operator's Go (:class:`bikesim.protocol.protocol.StartSettings`).

The trial's file runs from its first tick: the rider, the bicycle, the rig and the platform
run and are recorded while the traffic waits. The moment the rule is met (a SUMO step) is
the trial's start: every vehicle's designed times are that moment plus the plan's, so its
gaps are exactly the designed ones, and the trial's timeout counts from it. The waiting is
logged: a ``traffic_start`` event at the start moment, and the summary's ``start``
(:meth:`TrialStartGate.measures`).
"""

from __future__ import annotations

import time
from collections.abc import Callable

from bikesim.errors import BikesimError
from bikesim.foundation.signal_names import BIKE_SPEED
from bikesim.hil.pacing import Pacer
from bikesim.protocol.protocol import StartSettings
from bikesim.session.control import OperatorAbort, SessionControl
from bikesim.sim.component import Component, TrialContext
from bikesim.sim.events import EventLog

START_WAIT_LIMIT = 3600.0
"""s; a trial whose traffic has not started after this long ends ``aborted`` (a rider who
never settles, an operator who never gives Go) rather than recording for ever."""

SIMULATED_START = "at once (simulated)"
"""The summary's ``start.met`` of a run that is not paced in real time: it meets any rule
at its first step."""

SYNTHETIC_START = "at once (synthetic rider)"
"""The summary's ``start.met`` of a real-time trial of the synthetic rider, which judges the
lag at the trial's first step and so meets any rule there, as in a simulated run."""


def start_at_once(rule: str, met: str = SIMULATED_START) -> dict[str, object]:
    """The summary's ``start`` of a trial whose traffic started with the trial."""
    return {"rule": rule, "met": met, "waited_s": 0.0, "go_monotonic_s": None,
            "tick0_monotonic_s": None}


class TrialStartGate(Component):
    """Holds the trial's traffic until its start rule is met, then releases it.

    It steps with the traffic (``period_s``: SUMO's step) just before it in role order, so
    the traffic's first designed step is the very step at which the rule was met.
    ``release(sumo_step)`` is called once with the SUMO step index that executes the start
    moment (:meth:`bikesim.traffic.component.GapControlledTraffic.release`); None: nothing
    is held (the gate only looks for the operator's abort).
    ``control``: the operator's Go and abort (None: no operator; ``operator_go`` then
    needs one). Every step it also looks for the operator's abort, which ends the trial by
    the failsafe's path (:class:`OperatorAbort`), waiting or not.
    """

    role = "traffic"
    name = "start"
    reads = (BIKE_SPEED,)

    def __init__(self, settings: StartSettings, period_s: float,
                 release: Callable[[int], None] | None, control: SessionControl | None,
                 pacer: Pacer | None = None) -> None:
        super().__init__(period_s)
        self.settings, self.release, self.control, self.pacer = settings, release, control, pacer
        self.started_ns: int | None = None
        self.go_monotonic_s: float | None = None
        self.released_monotonic_s: float | None = None
        self._rest_since_ns: int | None = None

    def start(self, ctx: TrialContext) -> None:
        self.bus = ctx.bus
        self.events: EventLog = ctx.events
        self._dt_ns = ctx.clock.dt_ns
        self._limit_ns = round(START_WAIT_LIMIT * 1e9)
        if self.release is None:
            self.started_ns = 0  # nothing held: the traffic started with the trial
        if self.control is not None:
            # A Go or an abort given between trials is not this trial's.
            self.control.discard_go()
            self.control.abort_requested()

    def step(self, tick: int) -> None:
        control = self.control
        if control is not None:
            control.listen()
        if control is not None and control.abort_requested():
            raise OperatorAbort("aborted by the operator")
        if self.started_ns is not None:
            return
        stamp_ns = (tick + 1) * self._dt_ns  # the state the bus shows, and the SUMO step to run
        if self._met(stamp_ns, control):
            self.started_ns = stamp_ns
            self.events.record("traffic_start", stamp_ns, rule=self.settings.rule,
                               waited=stamp_ns / 1e9)
            assert self.release is not None
            self.release(round(stamp_ns / (self.period_s * 1e9)))
            self.released_monotonic_s = time.monotonic()
        elif stamp_ns >= self._limit_ns:
            raise BikesimError(f"the start rule {self.settings.rule} was not met within "
                                f"{START_WAIT_LIMIT:g} s")

    def _met(self, stamp_ns: int, control: SessionControl | None) -> bool:
        settings = self.settings
        if settings.rule == "operator_go":
            given = None if control is None else control.take_go()
            if given is None:
                return False
            self.go_monotonic_s = given
            return True
        if self.bus[BIKE_SPEED] >= settings.speed_below:
            self._rest_since_ns = None
            return False
        if self._rest_since_ns is None:
            self._rest_since_ns = stamp_ns
        return stamp_ns - self._rest_since_ns >= round(settings.settle * 1e9)

    def measures(self) -> dict[str, object]:
        """The summary's ``start``: the rule; ``met``, how it was met (``not met`` when the
        trial ended first); ``waited_s``, the start moment [s on the trial's clock, since
        its first tick]; for ``operator_go``, ``go_monotonic_s``, when the Go was given
        [s, ``time.monotonic()``]; and ``tick0_monotonic_s``, when the trial's tick 0 was
        due [s, ``time.monotonic()``], which maps the trial's clock onto the monotonic one
        (tick ``k`` is due ``k`` steps later)."""
        started = self.started_ns
        met = "not met" if started is None else (
            "operator's Go" if self.settings.rule == "operator_go"
            else f"at rest below {self.settings.speed_below:g} m/s for {self.settings.settle:g} s")
        return {"rule": self.settings.rule, "met": met,
                "waited_s": None if started is None else started / 1e9,
                "go_monotonic_s": self.go_monotonic_s,
                "tick0_monotonic_s": None if self.pacer is None else self.pacer.t0_ns / 1e9}
