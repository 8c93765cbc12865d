"""The recorder component: samples the bus into the trial file at the logging rate."""

from __future__ import annotations

import operator
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from bikesim.record import channels, foxglove_scene
from bikesim.record.mcap import TrialWriter
from bikesim.sim.clock import NS_PER_S
from bikesim.sim.component import Component, TrialContext
from bikesim.sim.signals import SignalBus
from bikesim.traffic.component import TrafficFrame
from bikesim.traffic.network import LaneShape

BIKE_FIELDS = ("s", "x", "y", "heading", "speed", "accel", "cadence", "crank_angle", "drive_force")
"""``/bike/state`` fields every bicycle has; a leaning bicycle adds lean, steer and more."""
RIDER_FIELDS = ("pedal_torque", "front_brake_force", "rear_brake_force")
"""``/rider/input`` fields every rider has; a steering rider adds its steer inputs."""

CHECKPOINT_NS = NS_PER_S
"""Flush and fsync once per simulated second, and whenever the trial's phase changes
(the moments a researcher least wants to lose)."""


def _tuple_getter(keys: tuple[str, ...]) -> Callable[[SignalBus], tuple[Any, ...]]:
    if len(keys) == 1:
        key = keys[0]
        return lambda bus: (bus[key],)
    return operator.itemgetter(*keys)


@dataclass(frozen=True, slots=True)
class SceneSetup:
    """What the 3-D replay draws besides the bus: every lane of the network, the
    bicycle's footprint (length, width [m]), and every how many log samples the
    replay (``/tf`` and ``/scene``) is written."""

    lanes: tuple[LaneShape, ...]
    bike_length: float
    bike_width: float
    samples_per_scene: int = 1


class TrialRecorder(Component):
    """Writes ``/bike/state``, ``/rider/input`` and ``/traffic/vehicles`` every period,
    and ``/trial/events`` as they are detected; with a :class:`SceneSetup`, also the
    Foxglove 3-D replay: ``/scene/static`` (the road and the bicycle, once), ``/tf``
    (the bicycle's pose) and ``/scene`` (the vehicles) every period."""

    role = "recorder"
    name = "recorder"

    def __init__(self, writer: TrialWriter, period_s: float, *,
                 bike_fields: tuple[str, ...] = BIKE_FIELDS,
                 rider_fields: tuple[str, ...] = RIDER_FIELDS,
                 scene: SceneSetup | None = None) -> None:
        """``bike_fields``/``rider_fields``: the ``bike.*``/``rider.*`` signals to log, without
        the prefix (what the loop's bicycle and rider publish)."""
        super().__init__(period_s)
        self.writer = writer
        self.bike_fields = bike_fields
        self.rider_fields = rider_fields
        self.scene = scene
        bike_keys = tuple(f"bike.{name}" for name in bike_fields)
        rider_keys = tuple(f"rider.{name}" for name in rider_fields)
        self.reads = (*bike_keys, *rider_keys, "traffic.frame")
        # itemgetter fetches many bus values in one C call; with several keys it
        # returns a tuple, with one a bare value, so wrap that case.
        self._bike_values_of = _tuple_getter(bike_keys)
        self._rider_values_of = _tuple_getter(rider_keys)

    def start(self, ctx: TrialContext) -> None:
        self.bus = ctx.bus
        self.events = ctx.events.events
        self.dt_ns = ctx.clock.dt_ns
        writer = self.writer
        self.events_channel = writer.add_channel(channels.TRIAL_EVENTS)
        self.summary_channel = writer.add_channel(channels.TRIAL_SUMMARY)
        self.bike_channel = writer.add_channel(channels.BIKE_STATE)
        self.rider_channel = writer.add_channel(channels.RIDER_INPUT)
        self.traffic_channel = writer.add_channel(channels.TRAFFIC_VEHICLES)
        scene = self.scene
        if scene is not None:
            self.tf_channel = writer.add_channel(foxglove_scene.tf_channel())
            self.scene_channel = writer.add_channel(foxglove_scene.scene_channel())
            static = writer.add_channel(foxglove_scene.scene_channel(
                foxglove_scene.STATIC_SCENE_TOPIC))
            writer.write(static, 0, foxglove_scene.road_scene(scene.lanes))
            writer.write(static, 0, foxglove_scene.bike_scene(scene.bike_length, scene.bike_width))
            # A vehicle SUMO no longer reports vanishes from the replay within a scene update.
            self._vehicle_lifetime = 2.5 * self.period_s * scene.samples_per_scene
            self._samples_to_scene = 0
            self._samples_per_scene = scene.samples_per_scene
            self._pose_of = _tuple_getter(("bike.x", "bike.y", "bike.heading",
                                           *(("bike.lean",) if "lean" in self.bike_fields else ())))
            self._pose: tuple[float, ...] = ()
            self._bike_length = scene.bike_length
        self._events_written = 0
        self._last_checkpoint_ns = 0
        self._last_sample_ns = -1
        self._bike_values: tuple[float, ...] = ()
        self._bike_bytes = b""
        self._rider_values: tuple[float, ...] = ()
        self._rider_bytes = b""
        self._sample(0)

    def step(self, tick: int) -> None:
        stamp = (tick + 1) * self.dt_ns
        self._sample(stamp)
        phase_changed = self._drain_events()
        if phase_changed or stamp - self._last_checkpoint_ns >= CHECKPOINT_NS:
            self.writer.checkpoint()
            self._last_checkpoint_ns = stamp

    def finish(self, ctx: TrialContext, end_tick: int) -> None:
        end_ns = end_tick * self.dt_ns
        if self._last_sample_ns != end_ns:
            self._sample(end_ns)
        self._drain_events()

    def _sample(self, stamp: int) -> None:
        bus = self.bus
        writer = self.writer
        bike = self._bike_values_of(bus)
        if bike != self._bike_values:
            # While the bicycle waits at the kerb its message repeats; encode it once.
            self._bike_values = bike
            self._bike_bytes = writer.encode(dict(zip(self.bike_fields, bike, strict=True)))
        writer.write_encoded(self.bike_channel, stamp, self._bike_bytes)
        rider = self._rider_values_of(bus)
        if rider != self._rider_values:
            self._rider_values = rider
            self._rider_bytes = writer.encode(dict(zip(self.rider_fields, rider, strict=True)))
        writer.write_encoded(self.rider_channel, stamp, self._rider_bytes)
        frame: TrafficFrame = bus["traffic.frame"]
        if self.scene is not None:
            self._sample_scene(stamp, frame)
        # One JSON array per vehicle (fields named once, in the schema) is several
        # times cheaper to encode than one object per vehicle, and is a table row.
        writer.write(self.traffic_channel, stamp, {"t": frame.stamp_ns / 1e9, "vehicles": frame.vehicles})
        self._last_sample_ns = stamp

    def _sample_scene(self, stamp: int, frame: TrafficFrame) -> None:
        """The 3-D replay, at the scene rate: what a person watches needs no more."""
        if self._samples_to_scene:
            self._samples_to_scene -= 1
            return
        self._samples_to_scene = self._samples_per_scene - 1
        writer = self.writer
        pose = self._pose_of(self.bus)
        if pose != self._pose:
            # At rest the transform repeats but for its stamp; Foxglove keeps the last one.
            self._pose = pose
            x, y, heading, *lean = pose
            writer.write(self.tf_channel, stamp, foxglove_scene.bike_transforms(
                stamp, x, y, heading, lean[0] if lean else 0.0, self._bike_length))
        writer.write(self.scene_channel, stamp, foxglove_scene.vehicle_scene(
            frame.stamp_ns, frame.vehicles, self._vehicle_lifetime))

    def _drain_events(self) -> bool:
        """Write the new events; True if a phase changed among them."""
        events = self.events
        if self._events_written == len(events):
            return False
        phase_changed = False
        for event in events[self._events_written:]:
            self.writer.write(self.events_channel, event.stamp_ns, event.as_message())
            phase_changed = phase_changed or event.kind == "phase"
        self._events_written = len(events)
        return phase_changed
