"""The bicycle as a lockstep component.

:class:`BicycleLongitudinal` rides the straight path only (a simulator without
lean, like the Hank simulator); :class:`WhippleBicycle` adds lean, steer and
planar motion from the Whipple model, steered by torque or by angle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal, NamedTuple

import numpy as np

from bikesim.foundation.geometry import RiderPath
from bikesim.foundation.jit import kernel
from bikesim.foundation.layout import SCALAR, offsets, pack, size
from bikesim.foundation.signal_names import (
    BIKE_ACCEL,
    BIKE_CADENCE,
    BIKE_CRANK_ANGLE,
    BIKE_DRIVE_FORCE,
    BIKE_HEADING,
    BIKE_LEAN,
    BIKE_LEAN_RATE,
    BIKE_OFFSET,
    BIKE_S,
    BIKE_SPEED,
    BIKE_STEER,
    BIKE_STEER_RATE,
    BIKE_STEER_TORQUE_REQUIRED,
    BIKE_X,
    BIKE_Y,
    BIKE_YAW,
    RIDER_FRONT_BRAKE_FORCE,
    RIDER_LEAN_TORQUE,
    RIDER_PEDAL_TORQUE,
    RIDER_REAR_BRAKE_FORCE,
    RIDER_STEER_ACCEL,
    RIDER_STEER_ANGLE,
    RIDER_STEER_RATE,
    RIDER_STEER_TORQUE,
    RIDER_UPRIGHT_SUPPORT,
    Signal,
)
from bikesim.sim.component import Component, QuietLimits, TrialContext, ends_quiet_run
from bikesim.vehicles.lateral import (
    WhippleLateral,
    heading_change,
    lean_acceleration,
    required_steer_torque,
    step_angle,
    step_torque,
)
from bikesim.vehicles.longitudinal import (
    CONSTANTS,
    Integrator,
    LongitudinalModel,
    LongitudinalParams,
    advance,
)

TWO_PI = 2.0 * math.pi

SteerInput = Literal["torque", "angle"]
"""``torque``: the rider applies a steer torque (synthetic riders); ``angle``: the
steer angle is measured (a rig's handlebar) and the required torque is an output."""


@dataclass(frozen=True, slots=True)
class BicycleInputs:
    """Which bus signals drive a bicycle: the pedal torque [N·m at the crank] (the rider's,
    or a pedal unit's estimate of it), the speed [m/s] when a rig's flywheel makes it (None:
    the model integrates its own), and the measured steer angle [rad], rate [rad/s] and
    acceleration [rad/s²] when steered by angle (a handlebar unit's, or the rider's)."""

    pedal_torque: Signal = RIDER_PEDAL_TORQUE
    speed: Signal | None = None
    steer: tuple[Signal, Signal, Signal] = (RIDER_STEER_ANGLE, RIDER_STEER_RATE, RIDER_STEER_ACCEL)


@kernel
def _quiet_ticks(constants: np.ndarray, s: float, speed: float, crank_angle: float,
                 torque: float, drive: float, brake: float, dt: float, rk4: bool, ticks: int,
                 metres_per_crank_radian: float,
                 limits: QuietLimits) -> tuple[int, float, float, float, float]:
    """Up to ``ticks`` of :meth:`BicycleLongitudinal.step`'s arithmetic with its inputs held,
    ending before a tick that starts at rest with no drive or ends at a standstill (the step
    decides whether it rests) or that :func:`~bikesim.sim.component.ends_quiet_run` leaves
    to the steps: (ticks advanced, s [m], speed [m/s], the speed a tick before [m/s], crank
    angle [rad])."""
    previous_speed = speed
    for advanced in range(ticks):
        if torque <= 0.0 and speed == 0.0:
            return advanced, s, speed, previous_speed, crank_angle
        new_s, new_speed = advance(constants, s, speed, drive, brake, dt, 0.0, rk4)
        if new_speed == 0.0 or ends_quiet_run(s, new_s, new_speed, limits):
            return advanced, s, speed, previous_speed, crank_angle
        if torque > 0.0:
            crank_angle = (crank_angle + (new_s - s) / metres_per_crank_radian) % TWO_PI
        previous_speed = speed
        s, speed = new_s, new_speed
    return ticks, s, speed, previous_speed, crank_angle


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
    advances_quietly = True
    writes: tuple[Signal, ...] = (BIKE_S, BIKE_SPEED, BIKE_ACCEL, BIKE_X, BIKE_Y,
                               BIKE_HEADING, BIKE_CADENCE, BIKE_CRANK_ANGLE,
                               BIKE_DRIVE_FORCE)
    reads: tuple[Signal, ...] = (RIDER_PEDAL_TORQUE, RIDER_FRONT_BRAKE_FORCE,
                              RIDER_REAR_BRAKE_FORCE)

    def __init__(self, params: LongitudinalParams, path: RiderPath, period_s: float,
                 integrator: Integrator = "rk4", *, crank_angle: float = math.pi / 4,
                 inputs: BicycleInputs = BicycleInputs()) -> None:
        """``crank_angle``: where the right crank starts [rad from top dead centre]; the
        default, 45° forward, is where riders put the pedal to push off. ``inputs``: the
        signals it reads; with a speed signal the speed is the rig's and the position
        follows it by the trapezoidal rule."""
        super().__init__(period_s)
        self.inputs = inputs
        self._pedal = inputs.pedal_torque
        self._speed_signal = inputs.speed
        self.reads = (inputs.pedal_torque, RIDER_FRONT_BRAKE_FORCE, RIDER_REAR_BRAKE_FORCE,
                      *(() if inputs.speed is None else (inputs.speed,)))
        self.initial_crank_angle = crank_angle % TWO_PI
        self.params = params
        self.model = LongitudinalModel(params)
        self.path = path
        self._rk4 = integrator == "rk4"  # the kernels take the choice as a flag
        self._cos = math.cos(path.heading)
        self._sin = math.sin(path.heading)
        # The crank turns 1/G of the wheel (G wheel revolutions per crank revolution).
        self._metres_per_crank_radian = params.wheel_radius * params.gear_ratio
        # On a flat or uphill road a bicycle at rest with no drive stays at rest.
        self._holds_at_rest = self.model.acceleration(0.0, 0.0, 0.0) <= 0.0

    def start(self, ctx: TrialContext) -> None:
        self.bus = ctx.bus
        self.resting = False
        self.s = 0.0
        self.speed = 0.0
        self.crank_angle = self.initial_crank_angle
        self._rest_is_published = True
        self._publish(0.0, 0.0)

    def step(self, tick: int) -> None:
        bus = self.bus
        torque = bus[self._pedal]
        previous_speed = self.speed
        given = math.nan if self._speed_signal is None else bus[self._speed_signal]
        if (torque <= 0.0 and previous_speed == 0.0 and self._rest_is_published and self._holds_at_rest
                and not given > 0.0):
            self.set_resting(True)
            return  # held at rest with no drive: nothing on the bus would change
        if self.resting:
            self.set_resting(False)
        drive = self.model.drive_force(torque)
        s0 = self.s
        brake = bus[RIDER_FRONT_BRAKE_FORCE] + bus[RIDER_REAR_BRAKE_FORCE]
        if given == given:  # the rig's flywheel makes the speed
            self.speed = given
            self.s = s0 + 0.5 * (previous_speed + given) * self.period_s
        else:
            self.s, self.speed = advance(self.model.constants, s0, previous_speed, drive, brake,
                                         self.period_s, 0.0, self._rk4)
        if torque > 0.0:
            self._turn_cranks(self.s - s0)
        self._rest_is_published = self.speed == 0.0 and previous_speed == 0.0
        self._publish(drive, (self.speed - previous_speed) / self.period_s)

    def advance_quietly(self, tick: int, ticks: int, limits: QuietLimits) -> int:
        """:meth:`step` for up to ``ticks`` ticks in one compiled call (see
        :class:`~bikesim.sim.master.Master`); only with the model's own speed."""
        if self._speed_signal is not None:
            return 0
        bus = self.bus
        torque = bus[self._pedal]
        drive = self.model.drive_force(torque)
        brake = bus[RIDER_FRONT_BRAKE_FORCE] + bus[RIDER_REAR_BRAKE_FORCE]
        advanced, s, speed, previous_speed, crank_angle = _quiet_ticks(
            self.model.constants, self.s, self.speed, self.crank_angle, torque, drive, brake,
            self.period_s, self._rk4, ticks, self._metres_per_crank_radian, limits)
        if advanced:
            self.s, self.speed, self.crank_angle = s, speed, crank_angle
            # Every tick advanced ended moving (a standstill ends the run before it).
            self._rest_is_published = False
            self._publish(drive, (speed - previous_speed) / self.period_s)
        return advanced

    def _turn_cranks(self, distance: float) -> None:
        """Engaged (the rider pushes), the cranks turn 1/G of the wheel's turn; freewheeling,
        they stay where they are (the callers only call it while the rider pushes)."""
        self.crank_angle = (self.crank_angle + distance / self._metres_per_crank_radian) % TWO_PI

    def _publish(self, drive: float, accel: float) -> None:
        bus = self.bus
        bus[BIKE_S] = self.s
        bus[BIKE_SPEED] = self.speed
        bus[BIKE_ACCEL] = accel
        bus[BIKE_X] = self.path.start_x + self.s * self._cos
        bus[BIKE_Y] = self.path.start_y + self.s * self._sin
        bus[BIKE_HEADING] = self.path.heading
        bus[BIKE_CADENCE] = self.speed / self._metres_per_crank_radian
        bus[BIKE_CRANK_ANGLE] = self.crank_angle
        bus[BIKE_DRIVE_FORCE] = drive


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
                 integrator: Integrator = "rk4", inputs: BicycleInputs = BicycleInputs()) -> None:
        super().__init__(params, path, period_s, integrator, inputs=inputs)
        self.lateral = lateral
        self.steer_input: SteerInput = steer_input
        # From the rear contact to the front of the footprint: the rear tyre
        # sticks out behind the contact by its radius.
        self.front_reach = length - lateral.params.rR
        steering = (RIDER_STEER_TORQUE,) if steer_input == "torque" else inputs.steer
        self._angle, self._rate, self._accel = inputs.steer
        self._published = _PUBLISHED if steer_input == "torque" else _PUBLISHED_BY_ANGLE
        self.writes = tuple(self._published)
        self.reads = (*self.reads, *steering, RIDER_LEAN_TORQUE, RIDER_UPRIGHT_SUPPORT)
        self._path_constants = pack(_PATH, dt=period_s, path_heading=path.heading,
                                    start_x=path.start_x, start_y=path.start_y, cos=self._cos,
                                    sin=self._sin, front_reach=self.front_reach,
                                    metres_per_crank_radian=self._metres_per_crank_radian)

    def start(self, ctx: TrialContext) -> None:
        self.bus = ctx.bus
        self.resting = False
        state = np.zeros(_STATE_SIZE)
        state[_CRANK] = self.initial_crank_angle
        state[_REAR_X] = self.path.start_x - self.front_reach * self._cos
        state[_REAR_Y] = self.path.start_y - self.front_reach * self._sin
        self._state = state
        self._rest_is_published = True
        _publish_whipple(self._path_constants, self.lateral.constants, state)
        self._publish_state()

    @property
    def speed(self) -> float:  # type: ignore[override]
        """Forward speed [m/s]."""
        return float(self._state[_SPEED])

    @property
    def s(self) -> float:  # type: ignore[override]
        """The front's distance along the path [m]."""
        return float(self._state[_FRONT_S])

    def step(self, tick: int) -> None:
        bus = self.bus
        torque = bus[self._pedal]
        supported = bus[RIDER_UPRIGHT_SUPPORT]
        state = self._state
        speed0 = state[_SPEED]
        given = math.nan if self._speed_signal is None else bus[self._speed_signal]
        if (torque <= 0.0 and speed0 == 0.0 and supported and self._rest_is_published
                and self._holds_at_rest and not given > 0.0):
            self.set_resting(True)
            return  # held upright at rest: nothing on the bus would change
        if self.resting:
            self.set_resting(False)
        brake = bus[RIDER_FRONT_BRAKE_FORCE] + bus[RIDER_REAR_BRAKE_FORCE]
        if self.steer_input == "torque":
            _step_whipple(self._path_constants, self.model.constants, self.lateral.constants,
                          state, torque, brake, given, supported, False, bus[RIDER_LEAN_TORQUE],
                          bus[RIDER_STEER_TORQUE], 0.0, 0.0, 0.0, self._rk4)
        else:
            _step_whipple(self._path_constants, self.model.constants, self.lateral.constants,
                          state, torque, brake, given, supported, True, bus[RIDER_LEAN_TORQUE], 0.0,
                          bus[self._angle], bus[self._rate], bus[self._accel], self._rk4)
        self._rest_is_published = state[_SPEED] == 0.0 and speed0 == 0.0 and supported
        self._publish_state()

    def advance_quietly(self, tick: int, ticks: int, limits: QuietLimits) -> int:
        """:meth:`step` for up to ``ticks`` ticks in one compiled call (see
        :class:`~bikesim.sim.master.Master`); only with the model's own speed."""
        if self._speed_signal is not None:
            return 0
        bus = self.bus
        by_angle = self.steer_input == "angle"
        advanced = _quiet_whipple(
            self._path_constants, self.model.constants, self.lateral.constants, self._state,
            bus[self._pedal], bus[RIDER_FRONT_BRAKE_FORCE] + bus[RIDER_REAR_BRAKE_FORCE],
            bus[RIDER_UPRIGHT_SUPPORT], by_angle, bus[RIDER_LEAN_TORQUE],
            0.0 if by_angle else bus[RIDER_STEER_TORQUE],
            bus[self._angle] if by_angle else 0.0, bus[self._rate] if by_angle else 0.0,
            bus[self._accel] if by_angle else 0.0, self._rk4, ticks, limits)
        if advanced:
            # Every tick advanced ended moving (a standstill ends the run before it).
            self._rest_is_published = False
            self._publish_state()
        return advanced

    def _publish_state(self) -> None:
        # One conversion of the whole array to floats, then plain dict stores: the
        # cheapest way to put the state on the bus from a compiled step.
        self.bus.update(zip(self._published, self._state[_FIRST_PUBLISHED:].tolist(), strict=False))


class _State(NamedTuple):
    """WhippleBicycle's state array: the state, then what it publishes; from ``speed`` on, the
    fields are in :data:`_PUBLISHED_BY_ANGLE` order."""

    travelled: int = SCALAR  # distance travelled [m]
    rear_x: int = SCALAR  # [m]
    rear_y: int = SCALAR  # [m]
    speed: int = SCALAR  # [m/s]
    crank: int = SCALAR  # crank angle [rad]
    lean: int = SCALAR  # φ [rad]
    steer: int = SCALAR  # δ [rad]
    lean_rate: int = SCALAR  # [rad/s]
    steer_rate: int = SCALAR  # [rad/s]
    yaw: int = SCALAR  # [rad], clockwise from the path
    front_s: int = SCALAR  # the front's distance along the path [m]
    accel: int = SCALAR  # [m/s²]
    front_x: int = SCALAR  # [m]
    front_y: int = SCALAR  # [m]
    heading: int = SCALAR  # [rad]
    cadence: int = SCALAR  # [rad/s]
    drive: int = SCALAR  # drive force [N]
    offset: int = SCALAR  # the rear contact to the right of the path [m]
    required: int = SCALAR  # the steer torque the prescribed steer motion needs [N·m]


class _PathConstants(NamedTuple):
    """WhippleBicycle's path constants, as its kernels read them."""

    dt: int = SCALAR  # [s]
    path_heading: int = SCALAR  # [rad]
    start_x: int = SCALAR  # [m]
    start_y: int = SCALAR  # [m]
    cos: int = SCALAR  # of the path heading
    sin: int = SCALAR
    front_reach: int = SCALAR  # from the rear contact to the footprint's front [m]
    metres_per_crank_radian: int = SCALAR  # [m/rad]


_STATE = offsets(_State)
(_TRAVELLED, _REAR_X, _REAR_Y, _SPEED, _CRANK, _LEAN, _STEER, _LEAN_RATE, _STEER_RATE,
 _YAW, _FRONT_S, _ACCEL, _FRONT_X, _FRONT_Y, _HEADING, _CADENCE, _DRIVE, _OFFSET,
 _REQUIRED) = _STATE
_STATE_SIZE = size(_STATE)
_PATH = offsets(_PathConstants)
_DT, _PATH_HEADING, _START_X, _START_Y, _COS, _SIN, _FRONT_REACH, _METRES_PER_CRANK_RADIAN = _PATH
_FIRST_PUBLISHED = _SPEED
_PUBLISHED = (BIKE_SPEED, BIKE_CRANK_ANGLE, BIKE_LEAN, BIKE_STEER, BIKE_LEAN_RATE,
              BIKE_STEER_RATE, BIKE_YAW, BIKE_S, BIKE_ACCEL, BIKE_X, BIKE_Y,
              BIKE_HEADING, BIKE_CADENCE, BIKE_DRIVE_FORCE, BIKE_OFFSET)
_PUBLISHED_BY_ANGLE = (*_PUBLISHED, BIKE_STEER_TORQUE_REQUIRED)


@kernel
def _step_whipple(c: np.ndarray, longitudinal: np.ndarray, lateral: np.ndarray, x: np.ndarray,
                  torque: float, brake: float, given_speed: float, supported: bool,
                  by_angle: bool, lean_torque: float, steer_torque: float, angle: float,
                  rate: float, accel: float, rk4: bool) -> None:
    """One step of :class:`WhippleBicycle` on its state array ``x``, in place: the
    longitudinal model first (or, with ``given_speed`` not NaN, the rig's speed [m/s]),
    then lean and steer at the step's starting speed, then the rear contact along the
    mean heading of the step."""
    dt = c[_DT]
    speed0 = x[_SPEED]
    drive = torque * longitudinal[CONSTANTS.drive_gain] if torque > 0.0 else 0.0
    travelled0 = x[_TRAVELLED]
    if given_speed == given_speed:  # a rig's flywheel makes the speed (NaN: it does not)
        speed = given_speed
        travelled = travelled0 + 0.5 * (speed0 + speed) * dt
    else:
        travelled, speed = advance(longitudinal, travelled0, speed0, drive, brake, dt, 0.0, rk4)
    distance = travelled - travelled0
    if torque > 0.0:
        # Engaged, the cranks turn 1/G of the wheel's turn; freewheeling, they stay.
        x[_CRANK] = (x[_CRANK] + distance / c[_METRES_PER_CRANK_RADIAN]) % TWO_PI
    steer0 = x[_STEER]
    required = 0.0
    if supported:
        lean = steer = lean_rate = steer_rate = 0.0  # the rider's foot holds it upright
    elif by_angle:
        # The measured steer acceleration is held over the step.
        h = 0.5 * dt
        angle_h, rate_h = angle + rate * h + 0.5 * accel * h * h, rate + accel * h
        steer, steer_rate = angle + rate * dt + 0.5 * accel * dt * dt, rate + accel * dt
        lean, lean_rate = step_angle(lateral, x[_LEAN], x[_LEAN_RATE], speed0, dt, angle, rate,
                                     accel, angle_h, rate_h, accel, steer, steer_rate, accel,
                                     lean_torque)
        lean_accel = lean_acceleration(lateral, lean, lean_rate, steer, steer_rate, accel, speed0,
                                       lean_torque)
        required = required_steer_torque(lateral, lean, lean_rate, lean_accel, steer, steer_rate,
                                         accel, speed0)
    else:
        lean, steer, lean_rate, steer_rate = step_torque(
            lateral, x[_LEAN], x[_STEER], x[_LEAN_RATE], x[_STEER_RATE], speed0, dt,
            lean_torque, steer_torque, lean_torque, steer_torque, lean_torque, steer_torque)
    yaw_change = heading_change(lateral, distance, steer0, steer)
    heading = c[_PATH_HEADING] - (x[_YAW] + 0.5 * yaw_change)  # yaw is clockwise
    x[_REAR_X] += distance * math.cos(heading)
    x[_REAR_Y] += distance * math.sin(heading)
    x[_YAW] += yaw_change
    x[_TRAVELLED] = travelled
    x[_SPEED] = speed
    x[_LEAN] = lean
    x[_STEER] = steer
    x[_LEAN_RATE] = lean_rate
    x[_STEER_RATE] = steer_rate
    x[_ACCEL] = (speed - speed0) / dt
    x[_DRIVE] = drive
    x[_REQUIRED] = required
    _publish_whipple(c, lateral, x)


@kernel
def _publish_whipple(c: np.ndarray, lateral: np.ndarray, x: np.ndarray) -> None:
    """Derive the published pose from the state: the front of the footprint, its distance
    along the path, the world heading, the cadence and the rear contact's offset."""
    heading = c[_PATH_HEADING] - x[_YAW]
    front_x = x[_REAR_X] + c[_FRONT_REACH] * math.cos(heading)
    front_y = x[_REAR_Y] + c[_FRONT_REACH] * math.sin(heading)
    dx, dy = front_x - c[_START_X], front_y - c[_START_Y]
    x[_FRONT_S] = dx * c[_COS] + dy * c[_SIN]
    x[_FRONT_X] = front_x
    x[_FRONT_Y] = front_y
    x[_HEADING] = heading
    x[_CADENCE] = x[_SPEED] / c[_METRES_PER_CRANK_RADIAN]
    # Offset of the rear contact to the right of the path (right normal of the path).
    rx, ry = x[_REAR_X] - c[_START_X], x[_REAR_Y] - c[_START_Y]
    x[_OFFSET] = rx * c[_SIN] - ry * c[_COS]


@kernel
def _quiet_whipple(c: np.ndarray, longitudinal: np.ndarray, lateral: np.ndarray, x: np.ndarray,
                   torque: float, brake: float, supported: bool, by_angle: bool,
                   lean_torque: float, steer_torque: float, angle: float, rate: float,
                   accel: float, rk4: bool, ticks: int, limits: QuietLimits) -> int:
    """Up to ``ticks`` of :func:`_step_whipple` on ``x`` with its inputs held, ending before
    a tick that starts at rest with no drive or ends at a standstill (the step decides
    whether it rests) or that :func:`~bikesim.sim.component.ends_quiet_run` leaves to the
    steps: the ticks advanced.
    ``x`` holds the state after the last of them."""
    before = np.empty_like(x)
    for advanced in range(ticks):
        if torque <= 0.0 and x[_SPEED] == 0.0:
            return advanced
        before[:] = x
        _step_whipple(c, longitudinal, lateral, x, torque, brake, np.nan, supported, by_angle,
                      lean_torque, steer_torque, angle, rate, accel, rk4)
        if x[_SPEED] == 0.0 or ends_quiet_run(before[_FRONT_S], x[_FRONT_S], x[_SPEED], limits):
            x[:] = before
            return advanced
    return ticks
