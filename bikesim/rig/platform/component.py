"""The motion platform in the lockstep loop: cueing after the vehicle dynamics.

Every platform period (10 ms by default) the component takes the vehicle's bus
signals, runs washout, inverse kinematics and the actuator limits
(:class:`~bikesim.rig.platform.cueing.MotionPlatform`) and publishes the cue and
the actuators for the recorder (``/platform/pose``, ``/platform/actuators``, the
``platform`` frame of ``/tf``). A limit that starts to bind is a ``platform_clamp``
event; forward kinematics that fails to converge is a ``platform_fk_failed`` event
(the platform keeps its last pose). At the end of the trial, aborted or not, the
platform returns home at limited speed (``platform_home`` event), and the fidelity
measures go to the trial summary under ``platform``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

from bikesim.record.channels import ChannelSpec, number_array, object_schema
from bikesim.record.recorder import BusChannel
from bikesim.rig.platform.cueing import MotionPlatform, PlatformConfig
from bikesim.sim.component import Component, TrialContext

FloatArray = npt.NDArray[np.float64]

POSE_FIELDS = ("pose", "command_pose", "tilt", "cued_specific_force", "vehicle_specific_force",
               "cued_angular_rate", "vehicle_angular_rate")
ACTUATOR_FIELDS = ("position", "velocity", "acceleration", "command", "flags")

_POSE_UNITS = "x, y, z [m] and roll, pitch, yaw [rad] relative to home"
PLATFORM_POSE = ChannelSpec("/platform/pose", "bikesim.PlatformPose", object_schema(
    "bikesim.PlatformPose",
    {
        "pose": number_array(f"the pose the limited actuators give: {_POSE_UNITS}", 6),
        "command_pose": number_array(f"the washout's pose: {_POSE_UNITS}", 6),
        "tilt": number_array("tilt coordination's roll and pitch [rad] (part of both poses)", 2),
        "cued_specific_force": number_array("specific force at the head on the platform "
                                            "[m/s²], rider's frame (x forward, y left, z up), "
                                            "one platform period before the stamp", 3),
        "vehicle_specific_force": number_array("the same on the vehicle [m/s²]", 3),
        "cued_angular_rate": number_array("angular velocity of the head on the platform "
                                          "[rad/s], rider's frame", 3),
        "vehicle_angular_rate": number_array("the same on the vehicle [rad/s]", 3),
    },
))
PLATFORM_ACTUATORS = ChannelSpec("/platform/actuators", "bikesim.PlatformActuators", object_schema(
    "bikesim.PlatformActuators",
    {
        "position": number_array("each actuator relative to home [m]"),
        "velocity": number_array("[m/s]"),
        "acceleration": number_array("[m/s²]"),
        "command": number_array("the inverse kinematics' demand, before the limits [m]"),
        "flags": {"type": "array", "items": {"type": "integer", "minimum": 0, "maximum": 7},
                  "description": "limits binding: 1 position, 2 velocity, 4 acceleration"},
    },
))


class PlatformComponent(Component):
    """The motion platform of ``config``, fed by the vehicle's ``bike.*`` signals.

    ``leaning``: the vehicle publishes ``bike.lean`` and ``bike.lean_rate`` (a Whipple
    bicycle or a motorcycle); otherwise the rider's frame stays upright. ``preset``:
    the name the summary reports.
    """

    role = "platform"
    name = "platform"

    def __init__(self, config: PlatformConfig, *, leaning: bool, preset: str) -> None:
        super().__init__(config.period)
        self.config = config
        self.preset = preset
        self.leaning = leaning
        self.platform = MotionPlatform(config)
        self.reads = ("bike.speed", "bike.accel", "bike.heading",
                      *(("bike.lean", "bike.lean_rate") if leaning else ()))
        self.writes = (*(f"platform.{name}" for name in POSE_FIELDS),
                       *(f"platform.actuator_{name}" for name in ACTUATOR_FIELDS))
        self.home_time: float | None = None
        self.home_positions: FloatArray | None = None
        """After the trial: the actuator positions [m] of every period of the return home."""

    def bus_channels(self) -> tuple[BusChannel, ...]:
        """What the recorder logs of the platform."""
        return (BusChannel.of_prefix(PLATFORM_POSE, "platform.", POSE_FIELDS),
                BusChannel.of_prefix(PLATFORM_ACTUATORS, "platform.actuator_", ACTUATOR_FIELDS))

    def start(self, ctx: TrialContext) -> None:
        self.bus = ctx.bus
        self.events = ctx.events
        self.dt_ns = ctx.clock.dt_ns
        self.platform.reset()
        self.home_time = None
        self._publish()

    def step(self, tick: int) -> None:
        bus = self.bus
        if self.leaning:
            report = self.platform.step_bike(bus["bike.speed"], bus["bike.accel"], bus["bike.heading"],
                                             bus["bike.lean"], bus["bike.lean_rate"])
        else:
            report = self.platform.step_bike(bus["bike.speed"], bus["bike.accel"], bus["bike.heading"])
        if report is not None:
            stamp = (tick + 1) * self.dt_ns
            for onset in report.clamp_onsets:
                self.events.record("platform_clamp", stamp, actuator=onset.name,
                                   position=bool(onset.flags & 1), velocity=bool(onset.flags & 2),
                                   acceleration=bool(onset.flags & 4))
            if report.forward_kinematics_failed:
                self.events.record("platform_fk_failed", stamp)
        if not self.platform.sample.repeated:
            self._publish()

    def _publish(self) -> None:
        sample = self.platform.sample
        bus = self.bus
        bus["platform.pose"] = sample.pose.tolist()
        bus["platform.command_pose"] = sample.command_pose.tolist()
        bus["platform.tilt"] = sample.tilt.tolist()
        bus["platform.cued_specific_force"] = sample.cued_specific_force.tolist()
        bus["platform.vehicle_specific_force"] = sample.vehicle_specific_force.tolist()
        bus["platform.cued_angular_rate"] = sample.cued_angular_rate.tolist()
        bus["platform.vehicle_angular_rate"] = sample.vehicle_angular_rate.tolist()
        bus["platform.actuator_position"] = sample.positions.tolist()
        bus["platform.actuator_velocity"] = sample.velocities.tolist()
        bus["platform.actuator_acceleration"] = sample.accelerations.tolist()
        bus["platform.actuator_command"] = sample.commands.tolist()
        bus["platform.actuator_flags"] = sample.flags.tolist()

    def finish(self, ctx: TrialContext, end_tick: int) -> None:
        """Bring the platform home at limited speed, whatever ended the trial."""
        rows = self.platform.return_home()
        self.home_positions = rows
        self.home_time = (len(rows) - 1) * self.period_s
        ctx.events.record("platform_home", end_tick * self.dt_ns, duration=self.home_time,
                          largest_offset=float(abs(rows[0]).max()))
        self._publish()

    def measures(self) -> dict[str, Any]:
        return {"kind": self.config.kind, "preset": self.preset,
                "actuators": list(self.platform.actuator_names), "home_time": self.home_time,
                **self.platform.fidelity().as_dict()}
