"""The scene stream's frames: the rider's eye and the vehicles where the bus puts them, at a
whole number of ticks, counted whether the server takes them or not."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from bikesim.display.protocol import decode
from bikesim.display.stream import SceneStream, display_period_ticks
from bikesim.foundation.frames import TrafficFrame
from bikesim.foundation.signal_names import BIKE_HEADING, BIKE_LEAN, BIKE_X, BIKE_Y, TRAFFIC_FRAME
from bikesim.sim.clock import Clock
from bikesim.sim.component import TrialContext
from bikesim.sim.events import EventLog, EventQueue
from bikesim.sim.phases import PhaseMachine
from bikesim.sim.signals import SignalBus


class _Collected:
    """A sink that keeps what it is given, and takes only what ``takes`` says."""

    def __init__(self, takes: bool = True) -> None:
        self.frames: list[bytes] = []
        self.controls: list[dict[str, Any]] = []
        self.takes = takes

    def send_frame(self, data: bytes) -> bool:
        self.frames.append(data)
        return self.takes

    def send_control(self, message: dict[str, Any]) -> bool:
        self.controls.append(message)
        return self.takes

    def feedback(self) -> list[dict[str, Any]]:
        return []

    def wait_for_world(self, trial: object) -> float | None:
        return None


def _context(bus: SignalBus) -> TrialContext:
    events = EventLog()
    return TrialContext(clock=Clock(), bus=bus, queue=EventQueue(), events=events,
                        phases=PhaseMachine(events, 1), rng=np.random.default_rng(0))


def test_60_hz_at_a_1_ms_step_is_every_17_ticks_and_144_hz_every_7() -> None:
    assert display_period_ticks(60.0, 0.001) == 17
    assert display_period_ticks(144.0, 0.001) == 7
    assert display_period_ticks(2000.0, 0.001) == 1


@given(x=st.floats(-100, 100), y=st.floats(-100, 100), heading=st.floats(-math.pi, math.pi),
       lean=st.floats(-0.6, 0.6))
def test_the_eye_is_its_height_from_the_wheels_line_leaning_to_the_riders_side(
        x: float, y: float, heading: float, lean: float) -> None:
    bus = SignalBus({BIKE_X: x, BIKE_Y: y, BIKE_HEADING: heading, BIKE_LEAN: lean,
                     TRAFFIC_FRAME: TrafficFrame(0)})
    stream = SceneStream(_Collected(), {"type": "world"}, 17, 0.001, eye_height=1.6, eye_back=0.9)
    stream.start(_context(bus))
    frame = stream.frame(16)
    ex, ey, ez = frame["eye"]
    forward = (math.cos(heading), math.sin(heading))
    right = (math.sin(heading), -math.cos(heading))
    dx, dy = ex - x, ey - y
    along = dx * forward[0] + dy * forward[1]
    across = dx * right[0] + dy * right[1]
    assert along == pytest.approx(-0.9, abs=1e-9)
    assert math.hypot(across, ez) == pytest.approx(1.6, abs=1e-9)
    assert math.atan2(across, ez) == pytest.approx(lean, abs=1e-9)  # right is positive
    assert frame["rider"] == [x, y, 0.0, heading, lean, 0.0]
    assert frame["tick"] == 17 and frame["t"] == pytest.approx(0.017)


def test_a_vehicle_is_given_by_its_centre_half_its_length_behind_its_front() -> None:
    # SUMO angle 0 is north: a car whose front is at (10, 20), heading north.
    row = ("car.0", "car", "north", 10.0, 20.0, 0.0, 13.9, 50.0, 5.0, 1.8, True)
    bus = SignalBus({BIKE_X: 0.0, BIKE_Y: 0.0, BIKE_HEADING: 0.0,
                     TRAFFIC_FRAME: TrafficFrame(0, [row])})
    stream = SceneStream(_Collected(), {"type": "world"}, 17, 0.001, eye_height=1.6, eye_back=0.9)
    stream.start(_context(bus))
    (vehicle,) = stream.frame(0)["vehicles"]
    vid, vtype, cx, cy, cz, heading, speed, length, width = vehicle
    assert (vid, vtype, speed, length, width, cz) == ("car.0", "car", 13.9, 5.0, 1.8, 0.0)
    assert heading == pytest.approx(math.pi / 2)
    assert (cx, cy) == pytest.approx((10.0, 17.5))


def test_frames_the_server_does_not_take_are_counted_as_dropped() -> None:
    bus = SignalBus({BIKE_X: 0.0, BIKE_Y: 0.0, BIKE_HEADING: 0.0, TRAFFIC_FRAME: TrafficFrame(0)})
    for takes in (True, False):
        sink = _Collected(takes)
        stream = SceneStream(sink, {"type": "world"}, 17, 0.001, eye_height=1.6, eye_back=0.9)
        ctx = _context(bus)
        stream.start(ctx)
        for k in range(5):
            stream.step(17 * k + 16)
        stream.finish(ctx, 85)
        measures = stream.measures()
        assert [decode(f)["seq"] for f in sink.frames] == [0, 1, 2, 3, 4]
        assert (measures["frames_sent"], measures["frames_dropped"]) == ((5, 0) if takes else (0, 5))
        assert measures["world_sent"] is takes
        assert [c["type"] for c in sink.controls] == ["world", "end"]
        assert measures["frames_drawn"] == 0 and measures["latency_p99_ms"] is None


def test_the_sync_patch_flips_at_each_change_of_phase_and_every_period_and_logs_each_flip() -> None:
    bus = SignalBus({BIKE_X: 0.0, BIKE_Y: 0.0, BIKE_HEADING: 0.0, TRAFFIC_FRAME: TrafficFrame(0)})
    stream = SceneStream(_Collected(), {"type": "world"}, 10, 0.001, eye_height=1.6, eye_back=0.9,
                         patch_period_ticks=100)
    ctx = _context(bus)
    stream.start(ctx)
    patches = []
    for k in range(30):  # frames at ticks 10, 20, ..., 300
        if k == 14:
            ctx.phases.advance("moving", ctx.clock.stamp_ns(150))  # a change of phase at 0.15 s
        patches.append(stream.frame(10 * k + 9)["patch"])
        stream.seq += 1
    flips = [e for e in ctx.events.events if e.kind == "sync_flip"]
    # Every 100 ticks (at 0.1 s), then at the phase change (0.15 s), then 100 ticks after it.
    assert [(e.stamp_ns, e.data["cause"]) for e in flips] == [
        (100_000_000, "period"), (150_000_000, "phase"), (250_000_000, "period")]
    assert [e.data["patch"] for e in flips] == [1, 0, 1]
    assert patches[9] == 1 and patches[14] == 0 and patches[24] == 1
    assert stream.measures()["sync_flips"] == 3


def test_the_sync_patch_flips_at_an_event_that_makes_a_lab_marker_and_not_at_others() -> None:
    bus = SignalBus({BIKE_X: 0.0, BIKE_Y: 0.0, BIKE_HEADING: 0.0, TRAFFIC_FRAME: TrafficFrame(0)})
    stream = SceneStream(_Collected(), {"type": "world"}, 10, 0.001, eye_height=1.6, eye_back=0.9,
                         patch_period_ticks=1000)
    ctx = _context(bus)
    stream.start(ctx)
    patches = []
    for k in range(10):  # frames at ticks 10, 20, ..., 100
        if k == 3:
            ctx.events.record("vehicle_arrive", ctx.clock.stamp_ns(35), lane="near", vehicle="near.001",
                              index=0)  # no marker
        if k == 6:
            ctx.events.record("gap_presented", ctx.clock.stamp_ns(65), lane="near", index=1)
        patches.append(stream.frame(10 * k + 9)["patch"])
        stream.seq += 1
    flips = [e for e in ctx.events.events if e.kind == "sync_flip"]
    # Only the marker's event flips it, in the first frame after it (tick 70).
    assert [(e.stamp_ns, e.data["cause"], e.data["patch"]) for e in flips] == [
        (70_000_000, "marker", 1)]
    assert patches == [0] * 6 + [1] * 4
