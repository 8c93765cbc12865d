"""The scene stream: the lockstep loop's side of the participant's view.

:class:`SceneStream` is a component that only reads the bus. At the display rate it builds a
``frame`` of the scene protocol (docs/scene-protocol.md) from the ridden vehicle's pose and
the traffic frame, and hands it to the view server (:class:`~bikesim.display.link.ViewServer`)
without waiting. What the renderers report back, each frame they drew and when, gives the
trial summary's ``display`` section: the frames sent, dropped and drawn, and the latency from
the loop to the screen.
"""

from __future__ import annotations

import math
import time
from typing import Any, Final, Protocol

import numpy as np

from bikesim.display.channels import DISPLAY_FRAME, DISPLAY_TIMING, DISPLAY_WORLD
from bikesim.display.protocol import VERSION, Message, encode, end_message
from bikesim.foundation.frames import TrafficFrame
from bikesim.foundation.signal_names import (
    BIKE_HEADING,
    BIKE_LEAN,
    BIKE_STEER,
    BIKE_X,
    BIKE_Y,
    TRAFFIC_FRAME,
)
from bikesim.record.mcap import TrialWriter
from bikesim.record.recorder import BusChannel
from bikesim.sim.component import Component, TrialContext
from bikesim.sim.phases import marker_name

FINAL_REPORTS_S: Final = 0.2
"""How long a trial's end waits for the renderers' last reports [s], after its last tick."""


class SceneSink(Protocol):
    """Where the stream's messages go (:class:`~bikesim.display.link.ViewServer`)."""

    def send_frame(self, data: bytes) -> bool: ...

    def send_control(self, message: Message) -> bool: ...

    def feedback(self) -> Any: ...

    def wait_for_world(self, trial: object) -> float | None: ...


def display_period_ticks(rate_hz: float, dt: float) -> int:
    """The whole number of ticks of ``dt`` [s] between frames nearest to ``rate_hz`` [Hz]."""
    return max(1, round(1.0 / (rate_hz * dt)))


class SceneStream(Component):
    """Sends ``world`` at the trial's start, a frame every ``period_ticks`` ticks of ``dt``
    [s], and ``end`` at its end, to ``sink``.

    ``eye_height`` [m] above the road and ``eye_back`` [m] behind the vehicle's front give
    the participant's eye; a leaning vehicle rolls it about the line where its wheels touch
    the road."""

    role = "recorder"
    name = "display"
    reads = (BIKE_X, BIKE_Y, BIKE_HEADING, TRAFFIC_FRAME)

    def __init__(self, sink: SceneSink, world: Message, period_ticks: int, dt: float,
                 eye_height: float, eye_back: float, patch_period_ticks: int | None = None) -> None:
        super().__init__(period_ticks * dt)
        self.sink, self.world = sink, world
        self.patch_period_ticks = patch_period_ticks
        self.patch = 0
        self.flips = 0
        self.last_flip_tick = 0
        self.last_phase = ""
        self.eye_height, self.eye_back = eye_height, eye_back
        self.rate_hz = 1.0 / (period_ticks * dt)
        self.sent = self.dropped = self.seq = 0
        self.latencies_ns: list[int] = []
        self.drawn_first_ns: int | None = None
        self.drawn_last_ns = 0
        self.server: Message = {}
        self.writer: TrialWriter | None = None

    def attach_file(self, writer: TrialWriter) -> None:
        """Keep the world and every frame in the trial's file, as they are sent."""
        self.writer = writer
        self.world_channel = writer.add_channel(DISPLAY_WORLD)
        self.frame_channel = writer.add_channel(DISPLAY_FRAME)

    def bus_channel(self) -> BusChannel:
        """``/display/timing``, sampled at the logging rate."""
        def sample() -> tuple[int, int, int, float | None]:
            latest = self.latencies_ns[-1] / 1e6 if self.latencies_ns else None
            return (self.sent, self.dropped, len(self.latencies_ns), latest)

        return BusChannel(DISPLAY_TIMING, ("frames_sent", "frames_dropped", "frames_drawn",
                                           "latency_ms"), source=sample)

    def start(self, ctx: TrialContext) -> None:
        self.bus = ctx.bus
        self.phases = ctx.phases
        self.events = ctx.events
        self.stamp_ns = ctx.clock.stamp_ns
        self.last_phase = ctx.phases.phase
        self.events_seen = len(ctx.events.events)
        self.dt = ctx.clock.dt
        # Only a leaning or steered vehicle publishes these; an upright one shows 0.
        self.leans = BIKE_LEAN in ctx.bus
        self.steers = BIKE_STEER in ctx.bus
        self.world_sent = self.sink.send_control(self.world)
        # Before the first tick, so that the participant sees the street from the trial's
        # start and the loop's timing is untouched.
        self.world_ready_ms = self.sink.wait_for_world(self.world.get("trial")) \
            if self.world_sent else None
        if self.writer is not None:
            self.writer.write_encoded(self.world_channel, 0, encode(self.world))

    def frame(self, tick: int) -> Message:
        """The scene at the time of tick ``tick + 1``, as a ``frame`` message."""
        bus = self.bus
        x, y, heading = bus[BIKE_X], bus[BIKE_Y], bus[BIKE_HEADING]
        lean = bus[BIKE_LEAN] if self.leans else 0.0
        steer = bus[BIKE_STEER] if self.steers else 0.0
        c, s = math.cos(heading), math.sin(heading)
        up, side = self.eye_height * math.cos(lean), self.eye_height * math.sin(lean)
        # The rider's right is (s, -c); a lean to the right carries the eye that way.
        eye = [x - self.eye_back * c + side * s, y - self.eye_back * s - side * c, up]
        traffic: TrafficFrame = bus[TRAFFIC_FRAME]
        vehicles = []
        for vid, vtype, _lane, fx, fy, angle, speed, _pos, length, width, _read in traffic.vehicles:
            h = math.radians(90.0 - angle)  # SUMO's angle: 0 north, clockwise
            half = 0.5 * length
            vehicles.append([vid, vtype, fx - half * math.cos(h), fy - half * math.sin(h), 0.0, h,
                             speed, length, width])
        return {"type": "frame", "version": VERSION, "seq": self.seq, "tick": tick + 1,
                "t": (tick + 1) * self.dt, "mono_ns": time.monotonic_ns(),
                "phase": self.phases.phase, "rider": [x, y, 0.0, heading, lean, steer],
                "eye": eye, "patch": self._patch(tick + 1), "vehicles": vehicles}

    def _patch(self, tick: int) -> int:
        """The sync patch at ``tick`` (0 black, 1 white): it flips at a change of phase, at
        an event that makes a lab marker (:func:`~bikesim.sim.phases.marker_name`; the LSL
        markers are stamped at the same events), and every patch period; each flip is a
        ``sync_flip`` event of the trial."""
        if self.patch_period_ticks is None:
            return 0
        phase = self.phases.phase
        marked = self._new_marker()
        cause = ("phase" if phase != self.last_phase else "marker" if marked
                 else "period" if tick - self.last_flip_tick >= self.patch_period_ticks else None)
        self.last_phase = phase
        if cause is not None:
            self.patch ^= 1
            self.flips += 1
            self.last_flip_tick = tick
            self.events.record("sync_flip", self.stamp_ns(tick), patch=self.patch, cause=cause,
                               frame=self.seq)
        return self.patch

    def _new_marker(self) -> bool:
        """Whether an event that makes a marker was recorded since the last frame."""
        events = self.events.events
        seen, self.events_seen = self.events_seen, len(events)
        return any(marker_name(event) is not None for event in events[seen:])

    def step(self, tick: int) -> None:
        data = encode(self.frame(tick))
        if self.writer is not None:
            self.writer.write_encoded(self.frame_channel, self.stamp_ns(tick + 1), data)
        if self.sink.send_frame(data):
            self.sent += 1
        else:
            self.dropped += 1
        self.seq += 1
        self.read_feedback()

    def read_feedback(self) -> None:
        """Take in what the renderers and the server reported since the last read
        (non-blocking); operator commands among them go on to the view's sink."""
        for message in self.sink.feedback():
            kind = message.get("type")
            if kind == "drawn":
                drawn_ns, sent_ns = message.get("drawn_ns"), message.get("mono_ns")
                if isinstance(drawn_ns, int | float) and isinstance(sent_ns, int | float):
                    self.latencies_ns.append(int(drawn_ns - sent_ns))
                    if self.drawn_first_ns is None:
                        self.drawn_first_ns = int(drawn_ns)
                    self.drawn_last_ns = int(drawn_ns)
            elif kind == "server":
                self.server = message

    def finish(self, ctx: TrialContext, end_tick: int) -> None:
        self.sink.send_control(end_message(end_tick, ctx.phases.outcome or "aborted"))
        deadline = time.monotonic() + FINAL_REPORTS_S
        while time.monotonic() < deadline:  # the last frames' reports are on their way
            self.read_feedback()
            time.sleep(0.01)

    def measures(self) -> dict[str, Any]:
        drawn = len(self.latencies_ns)
        span_s = (0.0 if self.drawn_first_ns is None
                  else (self.drawn_last_ns - self.drawn_first_ns) / 1e9)
        latency_ms = np.asarray(self.latencies_ns, dtype=float) / 1e6
        return {
            "rate_hz": self.rate_hz,
            "world_sent": self.world_sent,
            "world_ready_ms": self.world_ready_ms,
            "frames_sent": self.sent,
            "frames_dropped": self.dropped,
            "frames_drawn": drawn,
            "frames_skipped_by_server": int(self.server.get("frames_skipped", 0)),
            "sync_flips": self.flips,
            "fps": (drawn - 1) / span_s if drawn > 1 and span_s > 0 else 0.0,
            **{f"latency_{name}_ms": (float(np.percentile(latency_ms, q)) if drawn else None)
               for name, q in (("p50", 50), ("p99", 99), ("max", 100))},
        }
