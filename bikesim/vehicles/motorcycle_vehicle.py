"""The motorcycle of Arioui et al. (2010) as a lockstep component.

Arioui, Nehaoua, Hima, Séguy & Espié (2010), "Mechatronics, design, and
modeling of a motorcycle riding simulator", IEEE/ASME Trans. Mechatronics,
doi:10.1109/TMECH.2009.2035499: the longitudinal model of eq. 36
(:class:`~bikesim.vehicles.motorcycle_longitudinal.MotorcycleLongitudinalModel`)
and Sharp's (1971) lateral model of eq. 37
(:class:`~bikesim.vehicles.motorcycle_lateral.SharpLateralModel`), stepped together
at every period: the longitudinal model first, then the lateral one at the mean
of the step's start and end speeds, so that the distance the pose moves along
its heading is the trapezoid the longitudinal model integrates.

Frames. The lateral model works in the rider's path frame: x along the path
from its start, y to the right of it, yaw ψ positive to the right (SAE, as
Sharp's). Its position is A's, the ground point below the rear frame's centre
of mass, ``b`` ahead of the rear contact. The world heading is the path's
heading minus ψ (mathematical headings turn counter-clockwise).
"""

from __future__ import annotations

import math

import numpy as np

from bikesim.errors import BikesimError, InputError
from bikesim.foundation.geometry import RiderPath
from bikesim.foundation.jit import kernel, larger, smaller
from bikesim.foundation.signal_names import (
    BIKE_ACCEL,
    BIKE_CLUTCH_LOCKED,
    BIKE_ENGINE_RPM,
    BIKE_GEAR,
    BIKE_HEADING,
    BIKE_LEAN,
    BIKE_LEAN_RATE,
    BIKE_OFFSET,
    BIKE_REAR_WHEEL_SPEED,
    BIKE_S,
    BIKE_SPEED,
    BIKE_STEER,
    BIKE_STEER_RATE,
    BIKE_X,
    BIKE_Y,
    BIKE_YAW,
    RIDER_CLUTCH,
    RIDER_FRONT_BRAKE,
    RIDER_GEAR,
    RIDER_REAR_BRAKE,
    RIDER_STEER_TORQUE,
    RIDER_THROTTLE,
    RIDER_UPRIGHT_SUPPORT,
    Signal,
)
from bikesim.sim.component import Component, QuietLimits, TrialContext, ends_quiet_run
from bikesim.vehicles.motorcycle_lateral import (
    FRONT_FORCE,
    HEADING,
    LATERAL_STATES,
    LATERAL_VELOCITY,
    REAR_FORCE,
    ROLL,
    ROLL_RATE,
    STEER,
    STEER_RATE,
    YAW_RATE,
    FloatArray,
    SharpLateralModel,
    SharpParams,
    X,
    Y,
    descriptor_matrices,
)
from bikesim.vehicles.motorcycle_longitudinal import (
    RPM,
    LongitudinalState,
    MotorcycleLongitudinalModel,
    MotorcycleLongitudinalParams,
    RiderControls,
    longitudinal_step,
)

FullState = tuple[float, float, float, float, float, float, float, float, float, float, float]
"""Sharp's state ``(v, δ, φ, Y_r, Y_f, ψ̇, δ̇, φ̇)`` then ``(x, y, ψ)`` of A, in the
order of :mod:`bikesim.vehicles.motorcycle_lateral` (SI units, SAE signs)."""



@kernel
def _upright(x: float, y: float, heading: float) -> FullState:
    """Upright straight running with A at (x, y) [m] and yaw ``heading`` [rad]."""
    return (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, x, y, heading)


@kernel
def _lateral_step(mech: np.ndarray, rear_row: np.ndarray, front_row: np.ndarray,
                  large_lean: bool, state: FullState, supported: bool, distance: float,
                  steer_torque: float, speed: float, dt: float) -> FullState:
    """The full state after a step of ``dt`` [s] in which the motorcycle moved ``distance`` [m]
    at mean ``speed`` [m/s]: held upright by the rider (``supported``), straight along its
    heading; else Sharp's lateral step (:func:`sharp_step`) with ``steer_torque`` [N·m]."""
    if supported:
        heading = state[HEADING]
        return _upright(state[X] + distance * math.cos(heading),
                        state[Y] + distance * math.sin(heading), heading)
    return sharp_step(mech, rear_row, front_row, large_lean, state[0], state[1], state[2],
                      state[3], state[4], state[5], state[6], state[7], state[8], state[9],
                      state[10], steer_torque, speed, dt)


@kernel
def _quiet_ticks(c: np.ndarray, throttles: np.ndarray, speeds_rpm: np.ndarray,
                 table: np.ndarray, position: float, speed: float, front: float, rear: float,
                 engine_speed: float, state_gear: int, locked: bool, ratio: float,
                 throttle: float, front_brake: float, rear_brake: float, clutch: float,
                 gear: int, dt: float, mech: np.ndarray, rear_row: np.ndarray,
                 front_row: np.ndarray, large_lean: bool, state: FullState, supported: bool,
                 steer_torque: float, ahead: float, ticks: int, limits: QuietLimits
                 ) -> tuple[int, float, float, float, float, float, bool, float, FullState]:
    """Up to ``ticks`` of :meth:`MotorcycleVehicle.step`'s arithmetic with the controls,
    ``supported`` and the steer torque [N·m] held: the longitudinal step, then either
    upright straight running along the heading (``supported``) or Sharp's lateral step
    (:func:`sharp_step`) at the step's mean speed. It ends before a tick that
    :func:`~bikesim.sim.component.ends_quiet_run` leaves to the steps (for the front,
    ``ahead`` [m] before A), or that leaves a supported motorcycle's longitudinal state as
    it was (the step then rests): (ticks advanced, the longitudinal state's position, speed,
    wheel spins, engine speed and clutch lock, the speed a tick before, and the full
    lateral state)."""
    front_along = state[X] + ahead * math.cos(state[HEADING])
    previous_speed = speed
    advanced = 0
    while advanced < ticks:
        (new_position, new_speed, new_front, new_rear, new_engine,
         new_locked) = longitudinal_step(c, throttles, speeds_rpm, table, position, speed, front,
                                         rear, engine_speed, state_gear, locked, ratio, throttle,
                                         front_brake, rear_brake, clutch, gear, dt)
        if supported and (new_position == position and new_speed == speed
                          and new_front == front and new_rear == rear
                          and new_engine == engine_speed and gear == state_gear
                          and new_locked == locked):
            break
        new_state = _lateral_step(mech, rear_row, front_row, large_lean, state, supported,
                                  new_position - position, steer_torque,
                                  0.5 * (speed + new_speed), dt)
        new_front_along = new_state[X] + ahead * math.cos(new_state[HEADING])
        if ends_quiet_run(front_along, new_front_along, new_speed, limits):
            break
        previous_speed = speed
        position, speed, front, rear, engine_speed = (new_position, new_speed, new_front,
                                                      new_rear, new_engine)
        locked, state_gear, state, front_along = new_locked, gear, new_state, new_front_along
        advanced += 1
    return advanced, position, speed, front, rear, engine_speed, locked, previous_speed, state


# Past this roll the motorcycle lies on the ground (as in motorcycle_lateral).
_MAX_ROLL = math.radians(80.0)

# Where A(u) = E⁻¹F0 + u·E⁻¹F1 can be nonzero (the structure of Sharp's equations):
# the mechanical rows (lateral, yaw, steer and roll accelerations) and the two
# tyre lag rows; the steer and roll rows are the kinematic δ̇ and φ̇.
_MECHANICAL = (LATERAL_VELOCITY, YAW_RATE, STEER_RATE, ROLL_RATE)
_PATTERN: dict[int, tuple[tuple[int, ...], tuple[int, ...]]] = {
    **{row: ((STEER, ROLL, REAR_FORCE, FRONT_FORCE, STEER_RATE), (YAW_RATE, STEER_RATE, ROLL_RATE))
       for row in _MECHANICAL},
    REAR_FORCE: ((LATERAL_VELOCITY, YAW_RATE), (ROLL, REAR_FORCE)),
    FRONT_FORCE: ((LATERAL_VELOCITY, YAW_RATE, STEER_RATE), (STEER, ROLL, FRONT_FORCE)),
    STEER: ((STEER_RATE,), ()),
    ROLL: ((ROLL_RATE,), ()),
}


class SharpStepper:
    """:meth:`SharpLateralModel.step` on plain floats: the same equations and the same
    classical RK4 with the inputs held, without an array per stage.

    The matrices are the model's own (``E⁻¹F0``, ``E⁻¹F1``, ``E⁻¹G`` and the
    large-lean gravity column), reduced to the entries that Sharp's equations
    can make nonzero; the constructor checks that every other entry is zero.
    """

    __slots__ = ("front", "large_lean", "mech", "rear")

    def __init__(self, model: SharpLateralModel) -> None:
        p = model.params
        e_mat, f0, f1, g_vec = descriptor_matrices(p)
        # Solved exactly as SharpLateralModel solves them, so the numbers are its own.
        a0 = _solve(e_mat, f0)
        a1 = _solve(e_mat, f1)
        b = _solve(e_mat, g_vec)
        tilt_rhs = np.zeros(LATERAL_STATES)
        tilt_rhs[ROLL_RATE] = p.g * p.mass_height
        tilt_rhs[STEER_RATE] = p.Mf * p.g * p.e + p.front_load * p.an
        tilt = _solve(e_mat, tilt_rhs)
        _check_pattern(a0, a1, b, tilt)
        self.large_lean = model.large_lean

        def mech(row: int) -> list[float]:
            # δ, φ, Y_r, Y_f, δ̇ (speed-free); ψ̇, δ̇, φ̇ (per unit speed); torque; tilt.
            return [*(float(a0[row, c]) for c in _PATTERN[row][0]),
                    *(float(a1[row, c]) for c in _PATTERN[row][1]), float(b[row]), float(tilt[row])]

        self.mech = np.array([mech(row) for row in _MECHANICAL])
        """Per mechanical row (lateral, yaw, steer, roll): A0's δ, φ, Y_r, Y_f and δ̇ entries,
        A1's ψ̇, δ̇ and φ̇, B, and the tilt column."""
        self.rear = np.array([a0[REAR_FORCE, LATERAL_VELOCITY], a0[REAR_FORCE, YAW_RATE],
                              a1[REAR_FORCE, ROLL], a1[REAR_FORCE, REAR_FORCE]])
        """The rear tyre lag row: A0's v and ψ̇ entries, A1's φ and Y_r."""
        self.front = np.array([a0[FRONT_FORCE, LATERAL_VELOCITY], a0[FRONT_FORCE, YAW_RATE],
                               a0[FRONT_FORCE, STEER_RATE], a1[FRONT_FORCE, STEER],
                               a1[FRONT_FORCE, ROLL], a1[FRONT_FORCE, FRONT_FORCE]])
        """The front tyre lag row: A0's v, ψ̇ and δ̇ entries, A1's δ, φ and Y_f."""

    def step(self, state: FullState, steer_torque: float, speed: float, dt: float) -> FullState:
        """Advance the full state by ``dt`` [s] at forward ``speed`` [m/s] with the rider's
        ``steer_torque`` [N·m] held (Sharp 1971; Arioui et al. 2010, eq. 37)."""
        return sharp_step(self.mech, self.rear, self.front, self.large_lean, *state, steer_torque,
                          speed, dt)


@kernel
def sharp_step(mech: np.ndarray, rear: np.ndarray, front: np.ndarray, large_lean: bool,
               v: float, d: float, p: float, yr: float, yf: float, r: float, dd: float,
               dp: float, x: float, y: float, psi: float, steer_torque: float, speed: float,
               dt: float) -> FullState:
    """:meth:`SharpStepper.step` on its coefficients (``mech``, ``rear``, ``front``,
    ``large_lean``) and the full state ``v`` ... ``psi``: the full state after ``dt`` [s]."""
    u = speed
    # The speed-dependent coefficients, once per step: per mechanical row the
    # constant term (torque), then δ, φ, Y_r, Y_f, δ̇, ψ̇, φ̇ and the tilt term.
    k = np.empty((4, 9))
    for row in range(4):
        m = mech[row]  # δ, φ, Y_r, Y_f, δ̇ (A0); ψ̇, δ̇, φ̇ (A1); B; tilt
        k[row, 0] = m[8] * steer_torque
        k[row, 1] = m[0]
        k[row, 2] = m[1]
        k[row, 3] = m[2]
        k[row, 4] = m[3]
        k[row, 5] = m[4] + u * m[6]
        k[row, 6] = u * m[5]
        k[row, 7] = u * m[7]
        k[row, 8] = m[9]
    lateral = (rear[0], rear[1], u * rear[2], u * rear[3], front[0], front[1], front[2],
               u * front[3], u * front[4], u * front[5], u)
    h = dt
    k1 = _rates(k, lateral, large_lean, v, d, p, yr, yf, r, dd, dp, psi)
    q = 0.5 * h
    k2 = _rates(k, lateral, large_lean, v + q * k1[0], d + q * k1[1], p + q * k1[2],
                yr + q * k1[3], yf + q * k1[4], r + q * k1[5], dd + q * k1[6], dp + q * k1[7],
                psi + q * k1[10])
    k3 = _rates(k, lateral, large_lean, v + q * k2[0], d + q * k2[1], p + q * k2[2],
                yr + q * k2[3], yf + q * k2[4], r + q * k2[5], dd + q * k2[6], dp + q * k2[7],
                psi + q * k2[10])
    k4 = _rates(k, lateral, large_lean, v + h * k3[0], d + h * k3[1], p + h * k3[2],
                yr + h * k3[3], yf + h * k3[4], r + h * k3[5], dd + h * k3[6], dp + h * k3[7],
                psi + h * k3[10])
    w = h / 6.0
    return (v + w * (k1[0] + 2.0 * (k2[0] + k3[0]) + k4[0]),
            d + w * (k1[1] + 2.0 * (k2[1] + k3[1]) + k4[1]),
            p + w * (k1[2] + 2.0 * (k2[2] + k3[2]) + k4[2]),
            yr + w * (k1[3] + 2.0 * (k2[3] + k3[3]) + k4[3]),
            yf + w * (k1[4] + 2.0 * (k2[4] + k3[4]) + k4[4]),
            r + w * (k1[5] + 2.0 * (k2[5] + k3[5]) + k4[5]),
            dd + w * (k1[6] + 2.0 * (k2[6] + k3[6]) + k4[6]),
            dp + w * (k1[7] + 2.0 * (k2[7] + k3[7]) + k4[7]),
            x + w * (k1[8] + 2.0 * (k2[8] + k3[8]) + k4[8]),
            y + w * (k1[9] + 2.0 * (k2[9] + k3[9]) + k4[9]),
            psi + w * (k1[10] + 2.0 * (k2[10] + k3[10]) + k4[10]))


@kernel
def _rates(k: np.ndarray, lateral: tuple[float, ...], large_lean: bool, v: float, d: float,
           p: float, yr: float, yf: float, r: float, dd: float, dp: float,
           psi: float) -> FullState:
    """Time derivative of the full state for the step's coefficients: ``k``, the mechanical
    rows', and ``lateral``, the tyre lag rows' (those times the speed where they scale with
    it) then the speed."""
    tv, tr, tp, ty, fv, fr, fdd, fd, fp, fy, u = lateral
    if large_lean:
        roll = smaller(larger(p, -_MAX_ROLL), _MAX_ROLL)
        n = math.tan(roll) - roll  # gravity grows as tan φ, not φ
    else:
        n = 0.0
    ch, sh = math.cos(psi), math.sin(psi)
    return (k[0, 0] + k[0, 1] * d + k[0, 2] * p + k[0, 3] * yr + k[0, 4] * yf + k[0, 5] * dd
            + k[0, 6] * r + k[0, 7] * dp + k[0, 8] * n,
            dd,
            dp,
            tv * v + tr * r + tp * p + ty * yr,
            fv * v + fr * r + fdd * dd + fd * d + fp * p + fy * yf,
            k[1, 0] + k[1, 1] * d + k[1, 2] * p + k[1, 3] * yr + k[1, 4] * yf + k[1, 5] * dd
            + k[1, 6] * r + k[1, 7] * dp + k[1, 8] * n,
            k[2, 0] + k[2, 1] * d + k[2, 2] * p + k[2, 3] * yr + k[2, 4] * yf + k[2, 5] * dd
            + k[2, 6] * r + k[2, 7] * dp + k[2, 8] * n,
            k[3, 0] + k[3, 1] * d + k[3, 2] * p + k[3, 3] * yr + k[3, 4] * yf + k[3, 5] * dd
            + k[3, 6] * r + k[3, 7] * dp + k[3, 8] * n,
            u * ch - v * sh,
            u * sh + v * ch,
            r)


def _solve(matrix: FloatArray, rhs: FloatArray) -> FloatArray:
    return np.asarray(np.linalg.solve(matrix, rhs), dtype=np.float64)


def _check_pattern(a0: FloatArray, a1: FloatArray, b: FloatArray, tilt: FloatArray) -> None:
    """The reduced step is exact only if A(u), B and the tilt column have Sharp's structure."""
    for row in range(LATERAL_STATES):
        speed_free, per_speed = _PATTERN[row]
        for col in range(LATERAL_STATES):
            if col not in speed_free and a0[row, col] != 0.0:
                raise BikesimError(f"Sharp model: unexpected coupling A0[{row}, {col}]")
            if col not in per_speed and a1[row, col] != 0.0:
                raise BikesimError(f"Sharp model: unexpected coupling A1[{row}, {col}]")
        if row not in _MECHANICAL and (b[row] != 0.0 or tilt[row] != 0.0):
            raise BikesimError(f"Sharp model: unexpected input in row {row}")
    if a0[STEER, STEER_RATE] != 1.0 or a0[ROLL, ROLL_RATE] != 1.0:
        raise BikesimError("Sharp model: the steer and roll rows must be δ̇ and φ̇")


def footprint_length(params: SharpParams) -> float:
    """Rear of the rear tyre to front of the front tyre [m]: ``R_r + wheelbase + R_f``.

    Upright and unsteered, each tyre reaches one wheel radius beyond its contact
    (Sharp 1971's geometry; 2.02 m for his standard machine).
    """
    return params.Rr + params.wheelbase + params.Rf


class MotorcycleVehicle(Component):
    """The Arioui et al. (2010) motorcycle in the loop: eq. 36 longitudinal, eq. 37 lateral.

    Reads the rider's controls with the units of
    :class:`~bikesim.vehicles.motorcycle_longitudinal.RiderControls`:
    ``rider.throttle``, ``rider.front_brake``, ``rider.rear_brake``, ``rider.clutch``
    [0..1] and ``rider.gear`` (0: neutral), plus ``rider.steer_torque`` [N·m] and
    ``rider.upright_support`` (the rider's feet on the ground: roll, steer and
    their rates are held at zero and the motorcycle runs straight along its heading,
    as the leaning bicycle does).

    Publishes what the bicycle publishes where it means the same, with its signs
    (SAE: positive to the right): ``bike.s`` (front of the footprint along the
    path) [m], ``bike.speed`` [m/s], ``bike.accel`` [m/s²], ``bike.x``/``bike.y``
    (front of the footprint) [m], ``bike.heading`` (world, mathematical) [rad],
    ``bike.lean`` (roll φ) and ``bike.steer`` (δ) [rad], ``bike.lean_rate`` and
    ``bike.steer_rate`` [rad/s], ``bike.yaw`` (rear frame relative to the path, ψ)
    [rad] and ``bike.offset`` (rear contact to the right of the path) [m]; and the
    motorcycle's own ``bike.engine_rpm`` [rev/min], ``bike.gear`` (engaged),
    ``bike.clutch_locked`` and ``bike.rear_wheel_speed`` (spin) [rad/s].

    ``length`` [m] is the footprint, rear tyre to front tyre (default
    :func:`footprint_length` of the lateral geometry); the front is
    ``length − R_r`` ahead of the rear contact, as the bicycle's. It starts at rest,
    upright, with the front at the path's start, in neutral with the engine idling.
    """

    role = "vehicle_dynamics"
    name = "motorcycle"
    advances_quietly = True
    writes: tuple[Signal, ...] = (BIKE_S, BIKE_SPEED, BIKE_ACCEL, BIKE_X, BIKE_Y,
                               BIKE_HEADING, BIKE_LEAN, BIKE_STEER, BIKE_LEAN_RATE,
                               BIKE_STEER_RATE, BIKE_YAW, BIKE_OFFSET, BIKE_ENGINE_RPM,
                               BIKE_GEAR, BIKE_CLUTCH_LOCKED, BIKE_REAR_WHEEL_SPEED)
    reads: tuple[Signal, ...] = (RIDER_THROTTLE, RIDER_FRONT_BRAKE, RIDER_REAR_BRAKE,
                              RIDER_CLUTCH, RIDER_GEAR, RIDER_STEER_TORQUE,
                              RIDER_UPRIGHT_SUPPORT)

    def __init__(self, longitudinal: MotorcycleLongitudinalParams, lateral: SharpParams,
                 path: RiderPath, period_s: float, *, length: float | None = None,
                 large_lean: bool = True) -> None:
        super().__init__(period_s)
        self.longitudinal_model = MotorcycleLongitudinalModel(longitudinal)
        self.lateral_model = SharpLateralModel(lateral, large_lean=large_lean)
        self.stepper = SharpStepper(self.lateral_model)
        self.path = path
        self.length = footprint_length(lateral) if length is None else length
        if not (math.isfinite(self.length) and self.length > lateral.Rr + lateral.b):
            raise InputError("must put the front ahead of the rear frame's centre of mass: "
                             f"> R_r + b = {lateral.Rr + lateral.b:.3f} (m)", field="length",
                             value=self.length, has_value=True)
        self.front_reach = self.length - lateral.Rr
        """Rear contact to the front of the footprint [m]."""
        self._rear_to_a = lateral.b
        self._cos = math.cos(path.heading)
        self._sin = math.sin(path.heading)

    def start(self, ctx: TrialContext) -> None:
        self.bus = ctx.bus
        self.longitudinal = LongitudinalState(
            engine_speed=self.longitudinal_model.params.idle_speed)
        # A upright on the path, b ahead of the rear contact: the front at the start.
        self.state = _upright(self._rear_to_a - self.front_reach, 0.0, 0.0)
        self._control_key: tuple[float, float, float, float, int] | None = None
        self._controls = RiderControls()
        self._resting = False
        self._publish(0.0)

    def step(self, tick: int) -> None:
        bus = self.bus
        key = (bus[RIDER_THROTTLE], bus[RIDER_FRONT_BRAKE], bus[RIDER_REAR_BRAKE],
               bus[RIDER_CLUTCH], bus[RIDER_GEAR])
        supported = bus[RIDER_UPRIGHT_SUPPORT]
        if key != self._control_key:
            # The rider changes the controls at its own period; validate them only then.
            self._controls = RiderControls(*key)
            self._control_key = key
        elif self._resting and supported:
            return  # a fixed point (held at rest, engine idling steadily): nothing would change
        before = self.longitudinal
        after = self.longitudinal_model.step(before, self._controls, self.period_s)
        self.longitudinal = after
        # The models are pure, so a state that a step leaves unchanged stays so while
        # the inputs do (the idle governor settles to one within seconds).
        self._resting = supported and after.speed == 0.0 and after == before
        stepper = self.stepper
        self.state = _lateral_step(stepper.mech, stepper.rear, stepper.front, stepper.large_lean,
                                   self.state, supported, after.position - before.position,
                                   bus[RIDER_STEER_TORQUE], 0.5 * (before.speed + after.speed),
                                   self.period_s)
        self._publish((after.speed - before.speed) / self.period_s)

    def advance_quietly(self, tick: int, ticks: int, limits: QuietLimits) -> int:
        """:meth:`step` for up to ``ticks`` ticks in one compiled call (see
        :class:`~bikesim.sim.master.Master`) with the controls of its last step, held upright
        on the path by the rider or leaning."""
        bus = self.bus
        key = (bus[RIDER_THROTTLE], bus[RIDER_FRONT_BRAKE], bus[RIDER_REAR_BRAKE],
               bus[RIDER_CLUTCH], bus[RIDER_GEAR])
        if key != self._control_key or self._resting:
            return 0  # new controls are validated by step()
        model = self.longitudinal_model
        controls = self._controls
        before = self.longitudinal
        stepper = self.stepper
        (advanced, position, speed, front, rear, engine, locked, previous_speed,
         state) = _quiet_ticks(
            model.constants, *model.engine_tables, before.position, before.speed,
            before.front_wheel_speed, before.rear_wheel_speed, before.engine_speed, before.gear,
            before.clutch_locked, model.overall_ratio(controls.gear), controls.throttle,
            controls.front_brake, controls.rear_brake, controls.clutch, controls.gear,
            self.period_s, stepper.mech, stepper.rear, stepper.front, stepper.large_lean,
            self.state, bus[RIDER_UPRIGHT_SUPPORT], bus[RIDER_STEER_TORQUE],
            self.front_reach - self._rear_to_a, ticks, limits)
        if advanced:
            self.longitudinal = LongitudinalState(position, speed, front, rear, engine,
                                                  controls.gear, locked)
            self.state = state
            self._publish((speed - previous_speed) / self.period_s)
        return advanced

    def rear_contact(self) -> tuple[float, float]:
        """World position (x, y) [m] of the rear tyre's contact."""
        state = self.state
        psi = state[HEADING]
        px = state[X] - self._rear_to_a * math.cos(psi)
        py = state[Y] - self._rear_to_a * math.sin(psi)
        return self._to_world(px, py)

    def _to_world(self, px: float, py: float) -> tuple[float, float]:
        # Path frame (along, right of the path) to world: right normal is (sin θ, −cos θ).
        return (self.path.start_x + px * self._cos + py * self._sin,
                self.path.start_y + px * self._sin - py * self._cos)

    def _publish(self, accel: float) -> None:
        bus = self.bus
        (_v, steer, roll, _yr, _yf, _r, steer_rate, roll_rate, ax, ay, psi) = self.state
        cos_psi, sin_psi = math.cos(psi), math.sin(psi)
        ahead = self.front_reach - self._rear_to_a  # A to the front of the footprint
        front_along, front_right = ax + ahead * cos_psi, ay + ahead * sin_psi
        x, y = self._to_world(front_along, front_right)
        longitudinal = self.longitudinal
        bus[BIKE_S] = front_along
        bus[BIKE_SPEED] = longitudinal.speed
        bus[BIKE_ACCEL] = accel
        bus[BIKE_X] = x
        bus[BIKE_Y] = y
        bus[BIKE_HEADING] = self.path.heading - psi  # ψ turns clockwise
        bus[BIKE_LEAN] = roll
        bus[BIKE_STEER] = steer
        bus[BIKE_LEAN_RATE] = roll_rate
        bus[BIKE_STEER_RATE] = steer_rate
        bus[BIKE_YAW] = psi
        bus[BIKE_OFFSET] = ay - self._rear_to_a * sin_psi
        bus[BIKE_ENGINE_RPM] = longitudinal.engine_speed / RPM
        bus[BIKE_GEAR] = longitudinal.gear
        bus[BIKE_CLUTCH_LOCKED] = longitudinal.clutch_locked
        bus[BIKE_REAR_WHEEL_SPEED] = longitudinal.rear_wheel_speed
