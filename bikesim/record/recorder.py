"""The recorder component: samples the bus into the trial file at the logging rate."""

from __future__ import annotations

import math
import operator
from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache
from typing import Any, Protocol, runtime_checkable

import orjson

from bikesim.foundation.frames import TrafficFrame
from bikesim.foundation.network import LaneShape
from bikesim.foundation.signal_names import (
    BIKE,
    BIKE_ACCEL,
    BIKE_CADENCE,
    BIKE_CRANK_ANGLE,
    BIKE_DRIVE_FORCE,
    BIKE_HEADING,
    BIKE_LEAN,
    BIKE_S,
    BIKE_SPEED,
    BIKE_X,
    BIKE_Y,
    PLATFORM_POSE,
    RIDER,
    RIDER_FRONT_BRAKE_FORCE,
    RIDER_PEDAL_TORQUE,
    RIDER_REAR_BRAKE_FORCE,
    TRAFFIC_FRAME,
    TRAFFIC_RUN_OUT,
    Signal,
    SignalPrefix,
    field_name,
)
from bikesim.record import channels, foxglove_scene
from bikesim.record.mcap import TrialWriter
from bikesim.sim.clock import NS_PER_S
from bikesim.sim.component import Component, TrialContext
from bikesim.sim.signals import SignalBus

BIKE_SIGNALS = (BIKE_S, BIKE_X, BIKE_Y, BIKE_HEADING, BIKE_SPEED, BIKE_ACCEL, BIKE_CADENCE,
                BIKE_CRANK_ANGLE, BIKE_DRIVE_FORCE)
"""The ``bike.*`` signals every bicycle has, in ``/bike/state``; a leaning bicycle adds lean,
steer and more."""
RIDER_SIGNALS = (RIDER_PEDAL_TORQUE, RIDER_FRONT_BRAKE_FORCE, RIDER_REAR_BRAKE_FORCE)
"""The ``rider.*`` signals every cyclist has, in ``/rider/input``; a steering rider adds its
steer inputs."""

CHECKPOINT_NS = NS_PER_S
"""Flush and fsync once per simulated second, and whenever the trial's phase changes
(the moments a researcher least wants to lose)."""


def _tuple_getter(keys: tuple[Signal, ...]) -> Callable[[SignalBus], tuple[Any, ...]]:
    if len(keys) == 1:
        key = keys[0]
        return lambda bus: (bus[key],)
    return operator.itemgetter(*keys)


@dataclass(frozen=True, slots=True)
class BusChannel:
    """A channel sampled from the bus at the logging rate: its message's field
    ``fields[i]`` is the bus signal ``signals[i]``, or, with ``source``, item ``i`` of what
    ``source()`` returns (a component's own outputs, sampled without putting them on the
    bus every tick)."""

    spec: channels.ChannelSpec
    fields: tuple[str, ...]
    signals: tuple[Signal, ...] = ()
    source: Callable[[], tuple[Any, ...]] | None = None

    @classmethod
    def of_signals(cls, spec: channels.ChannelSpec, prefix: SignalPrefix,
                   signals: tuple[Signal, ...]) -> BusChannel:
        """The channel that logs ``signals`` (all named ``prefix``…), each as the field of
        its name after the prefix."""
        return cls(spec, tuple(field_name(signal, prefix) for signal in signals), signals)


@runtime_checkable
class LoggedObserver(Protocol):
    """An observer of the bus (the participant's view) that keeps channels of its own in the
    trial's file: messages it writes itself, and one channel the recorder samples."""

    def attach_file(self, writer: TrialWriter) -> None:
        """Add its own channels to ``writer``, before the trial starts."""

    def bus_channel(self) -> BusChannel:
        """The channel the recorder samples at the logging rate."""


class _Sampled:
    """A :class:`BusChannel` being written: the last values and their encoding, so that a
    message that repeats (a bicycle waiting at the kerb) is encoded once."""

    __slots__ = ("channel", "encoded", "fields", "values", "values_of")

    def __init__(self, bus_channel: BusChannel, channel: Any) -> None:
        self.channel = channel
        self.fields = bus_channel.fields
        source = bus_channel.source
        self.values_of = (_tuple_getter(bus_channel.signals) if source is None
                          else lambda _bus: source())
        self.values: tuple[Any, ...] = ()
        self.encoded = b""


@dataclass(frozen=True, slots=True)
class SceneSetup:
    """What the 3-D replay draws besides the bus: every lane of the network, the
    bicycle's footprint (length, width [m]), and every how many log samples the
    replay (``/tf`` and ``/scene``) is written."""

    lanes: tuple[LaneShape, ...]
    bike_length: float
    bike_width: float
    samples_per_scene: int = 1
    platform: bool = False
    """Whether a motion platform publishes ``platform.pose`` (drawn under the bicycle)."""


@lru_cache(maxsize=16)  # a batch draws the same road and bicycle in every trial
def _static_scene(lanes: tuple[LaneShape, ...], bike_length: float, bike_width: float,
                  platform: bool) -> tuple[bytes, ...]:
    """``/scene/static``'s messages, encoded: the road, the bicycle and any platform."""
    return (orjson.dumps(foxglove_scene.road_scene(lanes)),
            orjson.dumps(foxglove_scene.bike_scene(bike_length, bike_width)),
            *((orjson.dumps(foxglove_scene.platform_scene()),) if platform else ()))


class TrialRecorder(Component):
    """Writes ``/bike/state``, ``/rider/input`` and any further :class:`BusChannel` (a
    rig's, a platform's) every period, and ``/trial/events`` as they are detected; with a
    :class:`SceneSetup`, also the Foxglove 3-D replay: ``/scene/static`` (the road and the
    bicycle, once), ``/tf`` (the bicycle's pose) and ``/scene`` (the vehicles) every
    period.

    ``/traffic/vehicles`` holds every SUMO state once, at its own time: each new one
    at a log sample, or at every SUMO step when the logging period is longer than
    ``sumo_step_s``, and after the trial the traffic's run-out (``traffic.run_out``). An
    arrival or pass is interpolated between two consecutive SUMO states, so the file
    holds both for every one of them."""

    role = "recorder"
    name = "recorder"

    def __init__(self, writer: TrialWriter, period_s: float, *,
                 sumo_step_s: float | None = None,
                 bike_signals: tuple[Signal, ...] = BIKE_SIGNALS,
                 rider_signals: tuple[Signal, ...] = RIDER_SIGNALS,
                 scene: SceneSetup | None = None,
                 extra_channels: tuple[BusChannel, ...] = ()) -> None:
        """``period_s``: the logging period [s]; ``sumo_step_s``: SUMO's step [s] (taken as
        the logging period if not given); ``bike_signals``/``rider_signals``: the
        ``bike.*``/``rider.*`` signals to log (what the loop's bicycle and rider publish)."""
        log_ns = round(period_s * NS_PER_S)
        sumo_ns = log_ns if sumo_step_s is None else round(sumo_step_s * NS_PER_S)
        # Stepping at both periods' greatest common divisor sees every SUMO state and
        # every log sample (the same period as the log's when SUMO's divides it).
        super().__init__(math.gcd(log_ns, sumo_ns) / NS_PER_S)
        self._log_ns = log_ns
        self.writer = writer
        self.bike_signals = bike_signals
        self.scene = scene
        self.bus_channels = (BusChannel.of_signals(channels.BIKE_STATE, BIKE, bike_signals),
                             BusChannel.of_signals(channels.RIDER_INPUT, RIDER, rider_signals),
                             *extra_channels)
        self.reads = (*(name for c in self.bus_channels for name in c.signals), TRAFFIC_FRAME,
                      TRAFFIC_RUN_OUT,
                      *((PLATFORM_POSE,) if scene is not None and scene.platform else ()))

    def start(self, ctx: TrialContext) -> None:
        self.bus = ctx.bus
        self.events = ctx.events.events
        self.dt_ns = ctx.clock.dt_ns
        writer = self.writer
        self.events_channel = writer.add_channel(channels.TRIAL_EVENTS)
        self.summary_channel = writer.add_channel(channels.TRIAL_SUMMARY)
        self._sampled = [_Sampled(c, writer.add_channel(c.spec)) for c in self.bus_channels]
        self.traffic_channel = writer.add_channel(channels.TRAFFIC_VEHICLES)
        scene = self.scene
        if scene is not None:
            self.tf_channel = writer.add_channel(foxglove_scene.tf_channel())
            self.scene_channel = writer.add_channel(foxglove_scene.scene_channel())
            static = writer.add_channel(foxglove_scene.scene_channel(
                foxglove_scene.STATIC_SCENE_TOPIC))
            for message in _static_scene(scene.lanes, scene.bike_length, scene.bike_width,
                                         scene.platform):
                writer.write_encoded(static, 0, message)
            # A vehicle SUMO no longer reports vanishes from the replay within a scene update.
            self._vehicle_scene = foxglove_scene.VehicleSceneEncoder(
                2.5 * self.period_s * scene.samples_per_scene)
            self._samples_to_scene = 0
            self._samples_per_scene = scene.samples_per_scene
            self._leans = BIKE_LEAN in self.bike_signals
            self._draws_platform = scene.platform
            self._pose_of = _tuple_getter((BIKE_X, BIKE_Y, BIKE_HEADING,
                                           *((BIKE_LEAN,) if self._leans else ()),
                                           *((PLATFORM_POSE,) if scene.platform else ())))
            self._pose: tuple[float, ...] = ()
            self._bike_length = scene.bike_length
        self._events_written = 0
        self._last_checkpoint_ns = 0
        self._last_sample_ns = -1
        self._traffic_logged_ns = -1  # the time of the last SUMO state written
        self._sample(0)

    def step(self, tick: int) -> None:
        stamp = (tick + 1) * self.dt_ns
        if stamp % self._log_ns:
            self._log_traffic(stamp, self.bus[TRAFFIC_FRAME])  # a SUMO step between samples
        else:
            self._sample(stamp)
        phase_changed = self._events_written != len(self.events) and self._drain_events()
        if phase_changed or stamp - self._last_checkpoint_ns >= CHECKPOINT_NS:
            self.writer.checkpoint()
            self._last_checkpoint_ns = stamp

    def finish(self, ctx: TrialContext, end_tick: int) -> None:
        end_ns = end_tick * self.dt_ns
        if self._last_sample_ns != end_ns:
            self._sample(end_ns)
        for frame in self.bus[TRAFFIC_RUN_OUT]:
            self._log_traffic(frame.stamp_ns, frame)
        self._drain_events()

    def _sample(self, stamp: int) -> None:
        # The channel handles are called directly, which spares a Python call per message.
        bus = self.bus
        for sampled in self._sampled:
            values = sampled.values_of(bus)
            if values != sampled.values:
                sampled.values = values
                sampled.encoded = orjson.dumps(dict(zip(sampled.fields, values, strict=False)))
            sampled.channel(sampled.encoded, stamp)
        frame: TrafficFrame = bus[TRAFFIC_FRAME]
        if self.scene is not None:
            self._sample_scene(stamp, frame)
        self._log_traffic(stamp, frame)
        self._last_sample_ns = stamp

    def _log_traffic(self, stamp: int, frame: TrafficFrame) -> None:
        """``/traffic/vehicles`` at ``stamp`` [ns], unless ``frame`` is already written."""
        if frame.stamp_ns == self._traffic_logged_ns:
            return
        self._traffic_logged_ns = frame.stamp_ns
        # One JSON array per vehicle (fields named once, in the schema) is several
        # times cheaper to encode than one object per vehicle, and is a table row.
        self.traffic_channel(orjson.dumps({"t": frame.stamp_ns / 1e9, "vehicles": frame.vehicles}),
                             stamp)

    def _sample_scene(self, stamp: int, frame: TrafficFrame) -> None:
        """The 3-D replay, at the scene rate: what a person watches needs no more."""
        if self._samples_to_scene:
            self._samples_to_scene -= 1
            return
        self._samples_to_scene = self._samples_per_scene - 1
        pose = self._pose_of(self.bus)
        if pose != self._pose:
            # At rest the transform repeats but for its stamp; Foxglove keeps the last one.
            self._pose = pose
            x, y, heading = pose[:3]
            transforms = foxglove_scene.bike_transforms(
                stamp, x, y, heading, pose[3] if self._leans else 0.0, self._bike_length)
            if self._draws_platform:
                transforms["transforms"].append(foxglove_scene.platform_transform(stamp, pose[-1]))
            self.tf_channel(orjson.dumps(transforms), stamp)
        self.scene_channel(self._vehicle_scene.encode(frame.stamp_ns, frame.vehicles), stamp)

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
