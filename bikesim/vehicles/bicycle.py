"""The bicycle as a lockstep component.

:class:`BicycleLongitudinal` rides the straight path only (a simulator without
lean, like the Hank simulator); :class:`WhippleBicycle` adds lean, steer and
planar motion from the Whipple model, steered by torque or by angle.
"""

from __future__ import annotations

import math
from typing import Literal

from bikesim.sim.component import Component, TrialContext
from bikesim.traffic.geometry import RiderPath
from bikesim.vehicles.lateral import LateralState, WhippleLateral
from bikesim.vehicles.longitudinal import Integrator, LongitudinalModel, LongitudinalParams

TWO_PI = 2.0 * math.pi

SteerInput = Literal["torque", "angle"]
"""``torque``: the rider applies a steer torque (synthetic riders); ``angle``: the
steer angle is measured (a rig's handlebar) and the required torque is an output."""


class BicycleLongitudinal(Component):
    """Straight-line bicycle: the front of the bicycle moves ``s`` metres along the path.

    Publishes ``bike.s`` (front of the bicycle along the path) [m], ``bike.speed``
    [m/s], ``bike.accel`` [m/s²], pose ``bike.x``/``bike.y`` of the front [m] and
    ``bike.heading`` [rad], ``bike.cadence`` [rad/s], ``bike.crank_angle`` [rad] and
    ``bike.drive_force`` [N].

    The cadence is the crank speed at which the pedals engage the freewheel,
    ``v / (r·G)``. The crank angle (of the right crank from top dead centre, in
    [0, 2π)) turns with the wheel while the rider pushes and stays where it is
    while the rider freewheels, so a rider's torque can vary over the pedal stroke.
    The rider's two brakes (``rider.front_brake_force``, ``rider.rear_brake_force``,
    each the braking force of its wheel at the road [N]) both slow the bicycle; on
    the straight path pitch, load transfer and wheel lock are not modelled, so
    they act as their sum.
    """

    role = "vehicle_dynamics"
    name = "bicycle"
    writes: tuple[str, ...] = ("bike.s", "bike.speed", "bike.accel", "bike.x", "bike.y",
                               "bike.heading", "bike.cadence", "bike.crank_angle",
                               "bike.drive_force")
    reads: tuple[str, ...] = ("rider.pedal_torque", "rider.front_brake_force",
                              "rider.rear_brake_force")

    def __init__(self, params: LongitudinalParams, path: RiderPath, period_s: float,
                 integrator: Integrator = "rk4", *, crank_angle: float = math.pi / 4) -> None:
        """``crank_angle``: where the right crank starts [rad from top dead centre]; the
        default, 45° forward, is where riders put the pedal to push off."""
        super().__init__(period_s)
        self.initial_crank_angle = crank_angle % TWO_PI
        self.params = params
        self.model = LongitudinalModel(params)
        self.path = path
        self.integrator: Integrator = integrator
        self._cos = math.cos(path.heading)
        self._sin = math.sin(path.heading)
        # The crank turns 1/G of the wheel (G wheel revolutions per crank revolution).
        self._metres_per_crank_radian = params.wheel_radius * params.gear_ratio
        # On a flat or uphill road a bicycle at rest with no drive stays at rest.
        self._holds_at_rest = self.model.acceleration(0.0, 0.0, 0.0) <= 0.0

    def start(self, ctx: TrialContext) -> None:
        self.bus = ctx.bus
        self.s = 0.0
        self.speed = 0.0
        self.crank_angle = self.initial_crank_angle
        self._rest_is_published = True
        self._publish(0.0, 0.0)

    def step(self, tick: int) -> None:
        bus = self.bus
        torque = bus["rider.pedal_torque"]
        previous_speed = self.speed
        if torque <= 0.0 and previous_speed == 0.0 and self._rest_is_published and self._holds_at_rest:
            return  # held at rest with no drive: nothing on the bus would change
        drive = self.model.drive_force(torque)
        s0 = self.s
        brake = bus["rider.front_brake_force"] + bus["rider.rear_brake_force"]
        self.s, self.speed = self.model.advance(s0, previous_speed, drive, brake,
                                                self.period_s, integrator=self.integrator)
        if torque > 0.0:
            self._turn_cranks(self.s - s0)
        self._rest_is_published = self.speed == 0.0 and previous_speed == 0.0
        self._publish(drive, (self.speed - previous_speed) / self.period_s)

    def _turn_cranks(self, distance: float) -> None:
        """Engaged (the rider pushes), the cranks turn 1/G of the wheel's turn; freewheeling,
        they stay where they are (the callers only call it while the rider pushes)."""
        self.crank_angle = (self.crank_angle + distance / self._metres_per_crank_radian) % TWO_PI

    def _publish(self, drive: float, accel: float) -> None:
        bus = self.bus
        bus["bike.s"] = self.s
        bus["bike.speed"] = self.speed
        bus["bike.accel"] = accel
        bus["bike.x"] = self.path.start_x + self.s * self._cos
        bus["bike.y"] = self.path.start_y + self.s * self._sin
        bus["bike.heading"] = self.path.heading
        bus["bike.cadence"] = self.speed / self._metres_per_crank_radian
        bus["bike.crank_angle"] = self.crank_angle
        bus["bike.drive_force"] = drive


_UPRIGHT: LateralState = (0.0, 0.0, 0.0, 0.0)


class WhippleBicycle(BicycleLongitudinal):
    """A bicycle that leans, steers and moves in the plane (Meijaard et al. 2007).

    The longitudinal model moves the rear contact along the current heading;
    the lateral model (:class:`bikesim.vehicles.lateral.WhippleLateral`) is
    stepped at the speed of the step's start. While ``rider.upright_support``
    is set (at walking speed the rider holds the bicycle up with a foot) lean
    and steer stay zero. Beyond the longitudinal signals it publishes
    ``bike.lean``, ``bike.steer`` [rad], ``bike.lean_rate``, ``bike.steer_rate``
    [rad/s], ``bike.yaw`` (heading of the rear frame relative to the path,
    positive to the right) [rad], ``bike.offset`` (rear contact to the right of
    the path) [m] and, when steered by angle, ``bike.steer_torque_required`` [N·m].
    ``bike.s`` is the front's distance along the path, ``bike.x``/``bike.y`` the
    front of the footprint and ``bike.heading`` the world heading [rad].
    """

    def __init__(self, params: LongitudinalParams, path: RiderPath, period_s: float,
                 lateral: WhippleLateral, *, length: float, steer_input: SteerInput = "torque",
                 integrator: Integrator = "rk4") -> None:
        super().__init__(params, path, period_s, integrator)
        self.lateral = lateral
        self.steer_input: SteerInput = steer_input
        # From the rear contact to the front of the footprint: the rear tyre
        # sticks out behind the contact by its radius.
        self.front_reach = length - lateral.params.rR
        lateral_writes = ("bike.lean", "bike.steer", "bike.lean_rate", "bike.steer_rate",
                          "bike.yaw", "bike.offset")
        steering = (("rider.steer_torque",) if steer_input == "torque"
                    else ("rider.steer_angle", "rider.steer_rate", "rider.steer_accel"))
        self.writes = (*BicycleLongitudinal.writes, *lateral_writes,
                       *(("bike.steer_torque_required",) if steer_input == "angle" else ()))
        self.reads = (*BicycleLongitudinal.reads, *steering, "rider.lean_torque",
                      "rider.upright_support")

    def start(self, ctx: TrialContext) -> None:
        self.state = _UPRIGHT
        self.yaw = 0.0
        self.travelled = 0.0
        self.rear_x = self.path.start_x - self.front_reach * self._cos
        self.rear_y = self.path.start_y - self.front_reach * self._sin
        self.required_torque = 0.0
        super().start(ctx)

    def step(self, tick: int) -> None:
        bus = self.bus
        torque = bus["rider.pedal_torque"]
        speed0 = self.speed
        supported = bus["rider.upright_support"]
        if (torque <= 0.0 and speed0 == 0.0 and supported and self._rest_is_published
                and self._holds_at_rest):
            return  # held upright at rest: nothing on the bus would change
        drive = self.model.drive_force(torque)
        travelled0 = self.travelled
        self.travelled, self.speed = self.model.advance(
            travelled0, speed0, drive, bus["rider.front_brake_force"] + bus["rider.rear_brake_force"],
            self.period_s, integrator=self.integrator)
        distance = self.travelled - travelled0
        if torque > 0.0:
            self._turn_cranks(distance)
        steer0 = self.state[1]
        self.state = _UPRIGHT if supported else self._step_lateral(speed0)
        yaw_change = self.lateral.heading_change(distance, steer0, self.state[1])
        heading = self.path.heading - (self.yaw + 0.5 * yaw_change)  # yaw is clockwise
        self.rear_x += distance * math.cos(heading)
        self.rear_y += distance * math.sin(heading)
        self.yaw += yaw_change
        self._rest_is_published = self.speed == 0.0 and speed0 == 0.0 and supported
        self._publish(drive, (self.speed - speed0) / self.period_s)

    def _step_lateral(self, speed: float) -> LateralState:
        bus = self.bus
        dt = self.period_s
        if self.steer_input == "torque":
            return self.lateral.step_torque(self.state, speed, bus["rider.lean_torque"],
                                            bus["rider.steer_torque"], dt)
        angle, rate, accel = bus["rider.steer_angle"], bus["rider.steer_rate"], bus["rider.steer_accel"]

        def steer(tau: float) -> tuple[float, float, float]:
            # The measured steer acceleration is held over the step.
            return angle + rate * tau + 0.5 * accel * tau * tau, rate + accel * tau, accel

        lean, lean_rate = self.lateral.step_angle(self.state[0], self.state[2], speed, dt, steer,
                                                  bus["rider.lean_torque"])
        end = steer(dt)
        lean_accel = self.lateral.lean_acceleration(lean, lean_rate, end, speed,
                                                    bus["rider.lean_torque"])
        self.required_torque = self.lateral.required_steer_torque(lean, lean_rate, lean_accel, end,
                                                                  speed)
        return lean, end[0], lean_rate, end[1]

    def _publish(self, drive: float, accel: float) -> None:
        bus = self.bus
        heading = self.path.heading - self.yaw
        front_x = self.rear_x + self.front_reach * math.cos(heading)
        front_y = self.rear_y + self.front_reach * math.sin(heading)
        dx, dy = front_x - self.path.start_x, front_y - self.path.start_y
        bus["bike.s"] = dx * self._cos + dy * self._sin
        bus["bike.speed"] = self.speed
        bus["bike.accel"] = accel
        bus["bike.x"] = front_x
        bus["bike.y"] = front_y
        bus["bike.heading"] = heading
        bus["bike.cadence"] = self.speed / self._metres_per_crank_radian
        bus["bike.crank_angle"] = self.crank_angle
        bus["bike.drive_force"] = drive
        lean, steer, lean_rate, steer_rate = self.state
        bus["bike.lean"] = lean
        bus["bike.steer"] = steer
        bus["bike.lean_rate"] = lean_rate
        bus["bike.steer_rate"] = steer_rate
        bus["bike.yaw"] = self.yaw
        # Offset of the rear contact to the right of the path (right normal of u).
        rx, ry = self.rear_x - self.path.start_x, self.rear_y - self.path.start_y
        bus["bike.offset"] = rx * self._sin - ry * self._cos
        if self.steer_input == "angle":
            bus["bike.steer_torque_required"] = self.required_torque
