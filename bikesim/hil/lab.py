"""The lab's other instruments: each trial's markers and state on the session's LSL outlets.

:class:`LabStreams` is a component that only reads the bus and the trial's events
(:mod:`bikesim.hil.lsl` opens the outlets). At the log rate it pushes a sample of
:data:`~bikesim.hil.lsl.STATE_CHANNELS` to ``bikesim-state``, and a marker to
``bikesim-events`` for the trial's start and for every event that makes one
(:func:`bikesim.sim.phases.marker_name`): a JSON object with ``event`` (the marker's
name), ``participant``, ``trial``, ``t`` (the event's sim time [s], as in the file's
``/trial/events``) and the event's details.

Time stamps are on LSL's clock at the tick they describe:

- in real time (a :class:`~bikesim.hil.pacing.Pacer`), sim time ``t`` is due at
  ``t0 + t`` on the monotonic clock (tick k at ``t0 + k·dt``), so a sample or event at
  ``t`` is stamped ``t0 + t`` moved onto LSL's clock by the offset between the two clocks
  measured at the trial's start: a tick computed late is still stamped when it was due;
- otherwise (``--pace``, or as fast as possible) sim time does not follow a clock, and
  each is stamped with LSL's clock when the loop computed its tick (less how far inside
  the tick an interpolated event lies).

The mapping between LSL's clock, the monotonic clock and sim time is written to the trial
file's metadata at the trial's start (``lab_clock_start``) and end (``lab_clock_end``):
``sim_time``, ``monotonic`` and ``lsl`` [s] of one instant each, so the file lines up
with a LabRecorder recording. ``/lab/lsl`` logs, at the log rate, the LSL stamp each state
sample was given.
"""

from __future__ import annotations

import math
import time
from typing import TYPE_CHECKING, Any, Final

import orjson

from bikesim.foundation.frames import TrafficFrame
from bikesim.foundation.signal_names import (
    BIKE_HEADING,
    BIKE_LEAN,
    BIKE_SPEED,
    BIKE_X,
    BIKE_Y,
    RIDER_PEDAL_TORQUE,
    RIG_PEDAL_TORQUE,
    TRAFFIC_FRAME,
    Signal,
)
from bikesim.hil.lsl import LabOutlets, lsl_clock, nan_if_none
from bikesim.record.channels import ChannelSpec, object_schema
from bikesim.record.mcap import TrialWriter
from bikesim.record.recorder import BusChannel
from bikesim.sim.component import Component, TrialContext
from bikesim.sim.phases import marker_name
from bikesim.traffic.proximity import ProximityMeter

if TYPE_CHECKING:
    from bikesim.hil.pacing import Pacer
    from bikesim.protocol.load import LoadedExperiment
    from bikesim.protocol.planning import TrialPlan

LAB_LSL: Final = ChannelSpec("/lab/lsl", "bikesim.LabLsl", object_schema(
    "bikesim.LabLsl", {
        "lsl_time": {"type": ["number", "null"],
                     "description": "the LSL time stamp [s] of bikesim-state's sample of this "
                                    "log time (null before the first)"},
        "markers_sent": {"type": "integer", "minimum": 0,
                         "description": "markers pushed to bikesim-events since the trial started"},
    }))

_PEDAL_SIGNALS: Final = (RIG_PEDAL_TORQUE, RIDER_PEDAL_TORQUE)
"""Where the pedal torque is, in order of preference: the rig's unit measures the torque
the bicycle is driven by when there is one."""


def clock_offset() -> tuple[int, float]:
    """The monotonic clock [ns] and LSL's clock [s] read at one instant: the tightest of
    three reads of LSL's clock between two of the monotonic one."""
    best: tuple[int, int, float] | None = None
    for _ in range(3):
        before = time.monotonic_ns()
        lsl = lsl_clock()
        after = time.monotonic_ns()
        if best is None or after - before < best[0]:
            best = (after - before, (before + after) // 2, lsl)
    assert best is not None
    return best[1], best[2]


class LabStreams(Component):
    """One trial's markers and state on the session's ``outlets`` (see the module); ``pacer``:
    the trial's real-time pacer, None when sim time follows no clock."""

    role = "recorder"
    name = "lab"
    reads = (BIKE_X, BIKE_Y, BIKE_SPEED, BIKE_HEADING, TRAFFIC_FRAME)

    def __init__(self, outlets: LabOutlets, participant: str, trial: int, period_s: float,
                 lanes: tuple[str, ...], bike_length: float, bike_width: float,
                 pacer: Pacer | None = None) -> None:
        super().__init__(period_s)
        self.outlets, self.participant, self.trial = outlets, participant, trial
        self.lanes, self.bike_length, self.bike_width = lanes, bike_length, bike_width
        self.pacer = pacer
        self.writer: TrialWriter | None = None
        self.markers_sent = self.samples_sent = 0
        self.last_stamp: float | None = None
        self.last_t = -1.0  # sim time of the last state sample pushed [s]

    def attach_file(self, writer: TrialWriter) -> None:
        """The clock mapping goes to the trial's metadata; ``/lab/lsl`` to its channels."""
        self.writer = writer

    def bus_channel(self) -> BusChannel:
        """``/lab/lsl``, sampled at the logging rate."""
        return BusChannel(LAB_LSL, ("lsl_time", "markers_sent"),
                          source=lambda: (self.last_stamp, self.markers_sent))

    def start(self, ctx: TrialContext) -> None:
        self.bus = ctx.bus
        self.events = ctx.events.events
        self.dt_ns = ctx.clock.dt_ns
        self.events_seen = len(self.events)
        self.leans = BIKE_LEAN in ctx.bus
        self.pedal: Signal | None = next((s for s in _PEDAL_SIGNALS if s in ctx.bus), None)
        self.first = self._state()  # sim time 0, pushed once the clock's origin is known
        self.origin: float | None = None
        self.now_lsl = 0.0
        self.now_s = 0.0
        self.end_s = 0.0

    def stamp(self, t: float) -> float:
        """The LSL time stamp [s] of sim time ``t`` [s] (see the module)."""
        if self.origin is not None:
            return self.origin + t
        return self.now_lsl - (self.now_s - t)

    def step(self, tick: int) -> None:
        now_s = (tick + 1) * self.dt_ns / 1e9
        if self.pacer is None:
            self.now_lsl, self.now_s = lsl_clock(), now_s
        if self.samples_sent == 0:
            self._begin(now_s)
        self._markers()
        self._push_state(self._state(), now_s)

    def finish(self, ctx: TrialContext, end_tick: int) -> None:
        end_s = end_tick * self.dt_ns / 1e9
        if self.pacer is None:
            self.now_lsl, self.now_s = lsl_clock(), end_s
        if self.samples_sent == 0:
            self._begin(end_s)
        self._markers()
        if self.last_t != end_s:  # as the recorder does, a last sample at the trial's end
            self._push_state(self._state(), end_s)
        if self.writer is not None:
            if self.pacer is not None:
                monotonic_ns, lsl = clock_offset()
                due_ns = self.pacer.t0_ns + end_tick * self.dt_ns
                self.writer.add_metadata("lab_clock_end", _mapping(
                    end_s, due_ns / 1e9, due_ns / 1e9 + (lsl - monotonic_ns / 1e9)))
            else:
                self.writer.add_metadata("lab_clock_end", _mapping(
                    end_s, time.monotonic_ns() / 1e9, self.now_lsl))

    def measures(self) -> dict[str, Any]:
        return {"lsl": True, "markers_sent": self.markers_sent, "samples_sent": self.samples_sent,
                "stamped": "when due (real time)" if self.pacer is not None
                else "when computed (sim time follows no clock)"}

    def _begin(self, now_s: float) -> None:
        """The clock mapping at the trial's start, its start marker and its first sample."""
        if self.pacer is not None:
            monotonic_ns, lsl = clock_offset()
            t0 = self.pacer.t0_ns / 1e9
            self.origin = t0 + (lsl - monotonic_ns / 1e9)
            start = _mapping(0.0, t0, self.origin)
        else:
            start = _mapping(now_s, time.monotonic_ns() / 1e9, self.now_lsl)
        if self.writer is not None:
            self.writer.add_metadata("lab_clock_start", start)
        self._push_marker("trial_start", 0.0, {})
        self._push_state(self.first, 0.0)

    def _markers(self) -> None:
        events = self.events
        while self.events_seen < len(events):
            event = events[self.events_seen]
            self.events_seen += 1
            name = marker_name(event)
            if name is None:
                continue
            details = dict(event.data)
            if event.kind == "phase":
                details = {"outcome": details.get("phase"), "reason": details.get("reason", "")}
            self._push_marker(name, event.stamp_ns / 1e9, details)

    def _push_marker(self, name: str, t: float, details: dict[str, Any]) -> None:
        text = orjson.dumps({"event": name, "participant": self.participant, "trial": self.trial,
                             "t": t, **details}).decode()
        self.outlets.push_marker(text, self.stamp(t))
        self.markers_sent += 1

    def _push_state(self, values: list[float], t: float) -> None:
        stamp = self.stamp(t)
        self.outlets.push_state(values, stamp)
        self.last_stamp, self.last_t = stamp, t
        self.samples_sent += 1

    def _state(self) -> list[float]:
        """The bus now as :data:`~bikesim.hil.lsl.STATE_CHANNELS`."""
        bus = self.bus
        x, y, speed, heading = bus[BIKE_X], bus[BIKE_Y], bus[BIKE_SPEED], bus[BIKE_HEADING]
        lean = bus[BIKE_LEAN] if self.leans else math.nan
        pedal = bus[self.pedal] if self.pedal is not None else math.nan
        distance, ttc = self._nearest(x, y, speed, heading)
        return [x, y, speed, heading, lean, pedal, distance, ttc]

    def _nearest(self, x: float, y: float, speed: float, heading: float) -> tuple[float, float]:
        """The shortest footprint distance [m] and time-to-collision [s] to any vehicle of the
        current traffic state (NaN: none)."""
        frame: TrafficFrame = self.bus[TRAFFIC_FRAME]
        if not frame.vehicles:
            return math.nan, math.nan
        meter = ProximityMeter(self.lanes, self.bike_length, self.bike_width)
        ux, uy = math.cos(heading), math.sin(heading)
        half = 0.5 * self.bike_length
        meter.observe(frame.stamp_ns, (x - half * ux, y - half * uy, heading, self.bike_length,
                                       self.bike_width), (speed * ux, speed * uy), frame.vehicles)
        return (nan_if_none(min(m.value for m in meter.distance.values())),
                nan_if_none(min(m.value for m in meter.ttc.values())))


def _mapping(sim_time: float, monotonic: float, lsl: float) -> dict[str, str]:
    """One instant on the three clocks [s], as metadata strings."""
    return {"sim_time": repr(sim_time), "monotonic": repr(monotonic), "lsl": repr(lsl)}


def lab_streams(loaded: LoadedExperiment, plan: TrialPlan, participant: str, outlets: LabOutlets,
                pacer: Pacer | None) -> LabStreams:
    """The streams of ``participant``'s trial ``plan`` (of ``loaded``, as the participant
    rides it) on the session's ``outlets``."""
    experiment = loaded.experiment
    if loaded.motorcycle is not None:
        length, width = loaded.motorcycle.length, loaded.motorcycle.width
    else:
        assert experiment.bicycle is not None
        length, width = experiment.bicycle.length, experiment.bicycle.width
    return LabStreams(outlets, participant, plan.index, 1.0 / experiment.output.log_rate_hz,
                      tuple(crossing.name for crossing in loaded.scenario.crossings), length, width,
                      pacer)
