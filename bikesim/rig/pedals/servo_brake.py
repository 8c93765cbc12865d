"""``servo_brake``: the KAIST pedal resistance system, an AC servo and an MR brake in parallel.

Kwon et al., "KAIST Interactive Bicycle Simulator", Proc. IEEE ICRA 2001, 2313–2318, §4:
the rear wheel turns a wheel coupled to an AC servo (positive torque, e.g. downhill) and an
MR brake (the resistance, at low power and without the motor's heat). A velocity loop
makes the wheel turn at the speed the bicycle dynamics compute: a positive control torque
goes to the motor, a negative one to the brake. The wheel obeys
``I·θ̈ + c·θ̇ = τ_motor + τ_brake + τ_user`` (eq. 1), and the rider's torque is estimated as
``τ_user = I·θ̈ + c·θ̇ − τ_motor − τ_brake`` (eq. 2) from the measured wheel speed and the
torques commanded at the previous step; the estimate is what the dynamics receive.

The brake's torque (signed, against the wheel's motion) is the Bingham device of
:mod:`bikesim.rig.devices.mr`; its coil lags its command, and the estimator knows only the
command, as on the real rig. Inertia, damping, motor and brake values are assumed (Kwon
et al. give the design goals only: 79 km/h and half a rider's weight on a pedal).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from bikesim.foundation.jit import kernel
from bikesim.foundation.layout import SCALAR, numbered, offsets, pack, zeros
from bikesim.rig.devices.encoder import count_step, quantise
from bikesim.rig.devices.motor import (
    MP,
    MS,
    GearParams,
    MotorParams,
    gear_torque,
    motor_tick,
    new_motor_state,
)
from bikesim.rig.devices.mr import QP, MRParams, coil_step, dissipative_step, yield_torque
from bikesim.rig.devices.observer import new_observer_state, observe, observer_array
from bikesim.rig.devices.timing import RigTiming
from bikesim.rig.fidelity import accumulate, accumulate_estimate
from bikesim.rig.packing import out_part, pack_parts, part, stats_part
from bikesim.rig.pedals.base import OUT, PedalUnit
from bikesim.rig.unit import check_unit_params, senses_exactly, with_exact_sensing
from bikesim.vehicles.longitudinal import LongitudinalParams

FloatArray = npt.NDArray[np.float64]

KAIST_MOTOR = MotorParams(resistance=0.8, inductance=2.5e-3, torque_constant=0.6, back_emf_constant=0.6,
                          rotor_inertia=2e-4, current_limit=15.0, voltage_limit=300.0,
                          current_loop_bandwidth=800.0)
"""The AC servo in its dq frame (assumed values)."""

KAIST_BELT = GearParams(ratio=4.0, efficiency=0.97)
"""Servo turns per wheel turn (assumed)."""

KAIST_BRAKE = MRParams(yield_per_amp=20.0, max_yield=40.0, off_yield=0.2, viscous=0.01,
                       coil_current_limit=2.0, coil_time_constant=0.015)
"""The MR brake at the wheel (assumed values)."""


@dataclass(frozen=True, slots=True)
class ServoBrakeParams:
    """The KAIST pedal unit: wheel_inertia I [kg·m²] and wheel_damping c [N·m·s/rad] of the
    pedal system (the rotor's n²·J is added), the servo and its belt, the MR brake,
    velocity_bandwidth [Hz] of the wheel-speed loop, observer_corner [Hz] of the rider-torque
    estimator, encoder_counts per wheel revolution (0: exact) and the controller's timing."""

    wheel_inertia: float = 0.4
    wheel_damping: float = 0.02
    motor: MotorParams = field(default=KAIST_MOTOR)
    belt: GearParams = field(default=KAIST_BELT)
    brake: MRParams = field(default=KAIST_BRAKE)
    velocity_bandwidth: float = 10.0
    observer_corner: float = 20.0
    encoder_counts: int = 65_536
    timing: RigTiming = field(default_factory=RigTiming)

    def __post_init__(self) -> None:
        check_unit_params(self, positive=("wheel_inertia", "velocity_bandwidth", "observer_corner"),
                          non_negative=("wheel_damping",))

    @property
    def total_inertia(self) -> float:
        return self.wheel_inertia + self.belt.ratio**2 * self.motor.rotor_inertia

    @property
    def max_motor_torque(self) -> float:
        """Kt·i_max through the belt [N·m at the wheel], the most the servo can push."""
        return self.motor.max_torque * self.belt.ratio * self.belt.efficiency

    @property
    def device_limits(self) -> tuple[float, float]:
        """(motor, brake) [N·m at the wheel]: the servo's Kt·i_max through its belt, and the MR
        brake's largest yield torque (Kwon et al. 2001 §4)."""
        return self.max_motor_torque, self.brake.max_yield

    def ideal(self) -> ServoBrakeParams:
        return with_exact_sensing(self, motor=self.motor.ideal_version(),
                                  brake=replace(self.brake, coil_time_constant=0.0))

    @property
    def is_ideal(self) -> bool:
        return senses_exactly(self) and self.motor.ideal and self.brake.coil_time_constant == 0


class _Params(NamedTuple):
    """The KAIST unit's own parameters (part ``unit`` of its parameter buffer)."""

    dt: int = SCALAR               # [s]
    inertia: int = SCALAR          # I plus the rotor's n²·J [kg·m²]
    damping: int = SCALAR          # c [N·m·s/rad]
    belt_ratio: int = SCALAR       # n [-]
    belt_efficiency: int = SCALAR  # η [-]
    speed_gain: int = SCALAR       # the velocity loop's gain [N·m·s/rad]
    wheel_radius: int = SCALAR     # r [m]
    to_crank: int = SCALAR         # wheel torque to crank torque, G/η [-]
    count_step: int = SCALAR       # one encoder count [rad] (0: exact)
    loop: int = SCALAR             # the controller's loop period [ticks]
    ideal: int = SCALAR            # 1: perfect sensing and rendering


class _State(NamedTuple):
    """The KAIST unit's own state (part ``unit`` of its state buffer)."""

    wheel_speed: int = SCALAR        # [rad/s]
    wheel_angle: int = SCALAR        # [rad]
    last_counts: int = SCALAR        # the encoder at the controller's last loop [rad]
    measured_speed: int = SCALAR     # at the controller's last loop [rad/s]
    current_reference: int = SCALAR  # the servo's [A]
    brake_command: int = SCALAR      # the brake's yield torque wanted [N·m]
    tick: int = SCALAR
    estimate: int = SCALAR           # the rider's torque at the wheel [N·m]
    coil_current: int = SCALAR       # [A]
    estimator_counts: int = SCALAR   # the encoder at the last tick [rad]


class _ParamParts(NamedTuple):
    unit: int
    motor: int
    brake: int
    observer: int


class _StateParts(NamedTuple):
    unit: int
    motor: int
    observer: int


K = offsets(_Params)
X = offsets(_State)
PARAM_PARTS = numbered(_ParamParts)
STATE_PARTS = numbered(_StateParts)


@kernel
def servo_brake_tick(p: FloatArray, s: FloatArray, mp: FloatArray, ms: FloatArray, qp: FloatArray,
                     bp: FloatArray, bs: FloatArray, out: FloatArray, stats: FloatArray,
                     rider_torque: float, model_speed: float, model_accel: float) -> float:
    """One tick; returns the estimated pedal torque [N·m at the crank] for the dynamics."""
    dt, inertia, c, n, eta = p[K.dt], p[K.inertia], p[K.damping], p[K.belt_ratio], p[K.belt_efficiency]
    w = s[X.wheel_speed]
    w_des = model_speed / p[K.wheel_radius]
    a_des = model_accel / p[K.wheel_radius]
    tau_user = rider_torque / p[K.to_crank] if rider_torque > 0.0 else 0.0  # at the wheel
    ideal = p[K.ideal] != 0.0
    loop = int(p[K.loop])
    tick = int(s[X.tick])
    if tick % loop == 0:
        if ideal:
            wmeas = w
        else:
            q = quantise(s[X.wheel_angle], p[K.count_step])
            wmeas = 0.0 if tick == 0 else (q - s[X.last_counts]) / (loop * dt)
            s[X.last_counts] = q
        s[X.measured_speed] = wmeas
        # Velocity loop with the model's motion and the estimated rider torque fed forward.
        ctrl = inertia * a_des + c * w_des - s[X.estimate] + p[K.speed_gain] * (w_des - wmeas)
        if ctrl >= 0.0:
            s[X.current_reference] = ctrl / (n * eta * mp[MP.torque_constant])
            s[X.brake_command] = 0.0
        else:
            s[X.current_reference] = 0.0
            s[X.brake_command] = -ctrl
    s[X.tick] = tick + 1.0
    # Motor through the belt.
    tau_m = gear_torque(motor_tick(mp, ms, s[X.current_reference], w * n, 1.0), n, eta, w)
    # Brake coil and the Bingham fluid.
    s[X.coil_current] = coil_step(qp, s[X.coil_current], s[X.brake_command])
    tau_y = yield_torque(qp, s[X.coil_current])
    w_free = w + dt * (tau_user + tau_m - c * w) / inertia
    w_new = dissipative_step(w_free, tau_y, qp[QP.viscous], inertia, dt)
    tau_b = inertia * (w_new - w_free) / dt
    s[X.wheel_angle] += 0.5 * dt * (w + w_new)
    s[X.wheel_speed] = w_new
    # The estimator (eq. 2).
    if ideal:
        estimate = inertia * (w_new - w) / dt + c * w - tau_m - tau_b
    else:
        # Counts over this tick: the speed the estimator differentiates (through its filter).
        q_now = quantise(s[X.wheel_angle], p[K.count_step])
        w_est = (q_now - s[X.estimator_counts]) / dt
        s[X.estimator_counts] = q_now
        tau_m_cmd = s[X.current_reference] * n * eta * mp[MP.torque_constant]
        # The brake acts against the motion; the sign comes from the controller's speed, or
        # from the model's where the encoder has not yet counted.
        moving = s[X.measured_speed] if s[X.measured_speed] != 0.0 else w_des
        tau_b_cmd = (-math.copysign(min(s[X.brake_command], qp[QP.max_yield]), moving)
                     if moving != 0.0 else 0.0)
        estimate = observe(bp, bs, w_est, tau_m_cmd + tau_b_cmd)
    s[X.estimate] = estimate
    drive = estimate * p[K.to_crank]
    saturated = 1.0 if (abs(s[X.current_reference]) >= mp[MP.current_limit]
                        or s[X.brake_command] >= qp[QP.max_yield]) else 0.0
    desired = inertia * a_des + c * w_des - tau_user  # what the actuators should add
    rendered = tau_m + tau_b
    out[OUT.drive_torque] = drive
    out[OUT.speed] = w_new * p[K.wheel_radius]
    out[OUT.reported_speed] = model_speed
    out[OUT.desired_torque] = desired
    out[OUT.rendered_torque] = rendered
    out[OUT.device_speed] = w_new
    out[OUT.motor_current] = ms[MS.mean_current]
    out[OUT.brake_torque] = tau_b
    out[OUT.saturated] = saturated
    out[OUT.torque_estimate] = drive
    out[OUT.coil_current] = s[X.coil_current]
    accumulate(stats, desired, rendered, saturated, w_new * p[K.wheel_radius] - model_speed)
    accumulate_estimate(stats, drive, rider_torque if rider_torque > 0.0 else 0.0)
    return float(drive)


@kernel
def servo_brake_step(P: FloatArray, S: FloatArray, rider_torque: float, model_speed: float,
                     model_accel: float) -> float:
    """:func:`servo_brake_tick` on packed buffers (one call per tick)."""
    return servo_brake_tick(part(P, PARAM_PARTS.unit), part(S, STATE_PARTS.unit),
                            part(P, PARAM_PARTS.motor), part(S, STATE_PARTS.motor),
                            part(P, PARAM_PARTS.brake), part(P, PARAM_PARTS.observer),
                            part(S, STATE_PARTS.observer), out_part(S, STATE_PARTS),
                            stats_part(S, STATE_PARTS), rider_torque, model_speed, model_accel)


class ServoBrake(PedalUnit):
    """The KAIST pedal unit in front of a vehicle model ``vehicle`` (its wheel radius, chain
    gear and efficiency: the rider's crank torque τ reaches the wheel as ``τ·η/G``)."""

    kind = "servo_brake"

    def __init__(self, params: ServoBrakeParams, vehicle: LongitudinalParams, dt: float) -> None:
        super().__init__(dt)
        self.params = params
        self.vehicle = vehicle
        loop, _ = params.timing.ticks(dt)
        self._loop = loop
        inertia = params.total_inertia
        p = pack(K, dt=dt, inertia=inertia, damping=params.wheel_damping,
                 belt_ratio=params.belt.ratio, belt_efficiency=params.belt.efficiency,
                 speed_gain=inertia * 2.0 * math.pi * params.velocity_bandwidth,
                 wheel_radius=vehicle.wheel_radius,
                 to_crank=vehicle.gear_ratio / vehicle.drivetrain_efficiency,
                 count_step=count_step(params.encoder_counts), loop=loop,
                 ideal=1.0 if params.is_ideal else 0.0)
        self._P, _ = pack_parts(PARAM_PARTS, unit=p, motor=params.motor.array(dt),
                                brake=params.brake.array(dt),
                                observer=observer_array(inertia, params.wheel_damping,
                                                        params.observer_corner, dt))
        self.reset()

    def reset(self) -> None:
        self._s, self._ms, *_ = self._load_state(STATE_PARTS, tick=X.tick, loop=self._loop,
                                                 unit=zeros(X), motor=new_motor_state(),
                                                 observer=new_observer_state())

    def step(self, rider_torque: float, brake_force: float, model_speed: float,
             model_accel: float) -> float:
        return float(servo_brake_step(self._P, self._S, rider_torque, model_speed, model_accel))

    @staticmethod
    def brake_lever(vehicle: LongitudinalParams) -> float:
        """At the wheel, where the MR brake sits: r."""
        return vehicle.wheel_radius

    @property
    def wheel_speed(self) -> float:
        """The pedal system's wheel speed [rad/s]."""
        return float(self._s[X.wheel_speed])

    @property
    def emulated_mass(self) -> float:
        """The model's mass, rendered by the velocity loop (the wheel alone would be I/r²)."""
        return self.vehicle.effective_mass

    @property
    def intended_mass(self) -> float:
        return self.vehicle.effective_mass
