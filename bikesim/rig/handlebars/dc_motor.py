"""``dc_motor``: the SJTU handlebar force display (HFD), a geared DC motor on the fork.

Yin & Yin, Sensors and Actuators A 140 (2007) 65–74, doi:10.1016/j.sna.2007.06.018, §4: the
front wheel is replaced by a geared DC motor (at most 9 N·m at the handlebar, both ways,
through an H-bridge) whose armature current a PID loop controls; an encoder measures the
steer angle. The bar obeys ``M_h − M′_h,motor = J_h·β̈ + c_h·β̇`` (eq. 26) and the motor
renders the external steer torque of eq. 28 — road reaction, gyroscopic, gravitational and
the rider's steering torque — which :func:`eq28_components` takes from the Whipple model's
second row (Meijaard et al. 2007): inertial ``M₂·q̈``, gyroscopic and trail ``v·C1₂·q̇``,
gravitational ``g·K0₂·q`` and road reaction ``v²·K2₂·q``.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from bikesim.foundation.jit import kernel
from bikesim.foundation.layout import SCALAR, numbered, offsets, pack, size
from bikesim.rig.devices.motor import (
    MP,
    MS,
    GearParams,
    MotorParams,
    backlash_torque,
    gear_torque,
    motor_tick,
    new_motor_state,
)
from bikesim.rig.devices.timing import RigTiming
from bikesim.rig.fidelity import accumulate
from bikesim.rig.handlebars.base import OUT, C, HandlebarUnit, Y
from bikesim.rig.handlebars.sensing import common_array, controller_due, render_command, sense
from bikesim.rig.packing import UnitAndMotor, out_part, pack_parts, part, stats_part
from bikesim.rig.unit import check_unit_params, senses_exactly, with_exact_sensing
from bikesim.vehicles.whipple import WhippleParams, canonical_matrices

FloatArray = npt.NDArray[np.float64]

SJTU_HANDLEBAR_TORQUE_LIMIT = 9.0
"""N·m at the handlebar, Yin & Yin 2007 §4 ("a maximum resistance torque of 9 Nm")."""

SJTU_HFD_MOTOR = MotorParams(resistance=1.0, inductance=0.5e-3, torque_constant=0.06,
                             back_emf_constant=0.06, rotor_inertia=2e-5, current_limit=12.0,
                             voltage_limit=24.0, current_loop_bandwidth=800.0,
                             derivative_gain=1e-4)
"""A 24 V geared DC motor (assumed values; with the 14:1 gear it reaches the 9 N·m)."""

SJTU_HFD_GEAR = GearParams(ratio=14.0, efficiency=0.9)


@dataclass(frozen=True, slots=True)
class DcMotorHandlebarParams:
    """bar_inertia J_h [kg·m²] (fork and handlebar; the rotor's n²·J is added) and bar_damping
    c_h [N·m·s/rad] at the steer axis, the motor and gear, torque_limit [N·m], encoder_counts
    per steer revolution (0: exact; assumed, within the 8 kHz counter of §5), the filter
    corner of the measured rate [Hz], model_steer_inertia m22 [kg·m²] and the timing."""

    bar_inertia: float = 0.12
    bar_damping: float = 0.05
    motor: MotorParams = field(default=SJTU_HFD_MOTOR)
    gear: GearParams = field(default=SJTU_HFD_GEAR)
    torque_limit: float = SJTU_HANDLEBAR_TORQUE_LIMIT
    encoder_counts: int = 8192
    rate_filter: float = 40.0
    model_steer_inertia: float = 0.0
    timing: RigTiming = field(default_factory=RigTiming)

    def __post_init__(self) -> None:
        check_unit_params(self, positive=("bar_inertia", "torque_limit", "rate_filter"),
                          non_negative=("bar_damping", "model_steer_inertia"))

    @property
    def total_inertia(self) -> float:
        return self.bar_inertia + self.gear.ratio**2 * self.motor.rotor_inertia

    def ideal(self) -> DcMotorHandlebarParams:
        return with_exact_sensing(self, motor=self.motor.ideal_version(),
                                  gear=replace(self.gear, backlash=0.0))

    @property
    def is_ideal(self) -> bool:
        return senses_exactly(self) and self.motor.ideal and self.gear.backlash == 0


class _Params(NamedTuple):
    """The HFD's own parameters, after the common part :data:`C`."""

    torque_limit: int = SCALAR     # [N·m]
    gear_ratio: int = SCALAR       # n [-]
    gear_efficiency: int = SCALAR  # η [-]
    half_backlash: int = SCALAR    # [rad]
    free_inertia: int = SCALAR     # the motor side's inertia in the gap, at the bar [kg·m²]


class _State(NamedTuple):
    """The HFD's own state, after the common part :data:`Y`."""

    current_reference: int = SCALAR  # [A]


class _StateParts(NamedTuple):
    unit: int
    motor: int
    gap: int
    delay: int


D = offsets(_Params, start=size(C))
Z = offsets(_State, start=size(Y))
PARAM_PARTS = numbered(UnitAndMotor)
STATE_PARTS = numbered(_StateParts)


@kernel
def dc_motor_tick(p: FloatArray, s: FloatArray, mp: FloatArray, ms: FloatArray, gap: FloatArray,
                  delay: FloatArray, out: FloatArray, stats: FloatArray, rider_torque: float,
                  required: float) -> float:
    """One tick of the HFD; returns the steer angle [rad] the model receives."""
    dt, inertia, damping = p[C.dt], p[C.inertia], p[C.damping]
    n, eta, limit = p[D.gear_ratio], p[D.gear_efficiency], p[D.torque_limit]
    if controller_due(p, s):
        cmd = render_command(p, s, required)
        s[Y.command] = cmd
        wanted = min(max(cmd, -limit), limit)
        # The gear's losses depend on which way the power flows (see gear_torque).
        loss = eta if wanted * s[Y.rate] >= 0.0 else 1.0 / eta
        s[Z.current_reference] = wanted / (n * loss * mp[MP.torque_constant])
    rate = s[Y.rate]
    tau = gear_torque(motor_tick(mp, ms, s[Z.current_reference], rate * n, 1.0), n, eta, rate)
    tau = min(max(tau, -limit), limit)
    tau = backlash_torque(gap, tau, p[D.free_inertia], p[D.half_backlash], dt)
    s[Y.rate] = rate + dt * (rider_torque + tau - damping * rate) / inertia
    s[Y.angle] += dt * s[Y.rate]
    angle = sense(p, s, out, delay, rate, required)
    cmd = s[Y.command]
    saturated = 1.0 if abs(cmd) > limit or abs(s[Z.current_reference]) >= mp[MP.current_limit] else 0.0
    out[OUT.desired_torque] = cmd
    out[OUT.rendered_torque] = tau
    out[OUT.motor_current] = ms[MS.mean_current]
    out[OUT.saturated] = saturated
    accumulate(stats, cmd, tau, saturated, 0.0)
    return angle


@kernel
def dc_motor_step(P: FloatArray, S: FloatArray, rider_torque: float, required: float) -> float:
    """:func:`dc_motor_tick` on packed buffers (one call per tick)."""
    return dc_motor_tick(part(P, PARAM_PARTS.unit), part(S, STATE_PARTS.unit), part(P, PARAM_PARTS.motor),
                         part(S, STATE_PARTS.motor), part(S, STATE_PARTS.gap), part(S, STATE_PARTS.delay),
                         out_part(S, STATE_PARTS), stats_part(S, STATE_PARTS), rider_torque, required)


class DcMotorHandlebar(HandlebarUnit):
    """The SJTU HFD at ticks of ``dt`` [s]."""

    kind = "dc_motor"
    params: DcMotorHandlebarParams

    def __init__(self, params: DcMotorHandlebarParams, dt: float) -> None:
        super().__init__(dt)
        self.params = params
        common, self._latency = common_array(dt, params.total_inertia, params.bar_damping,
                                             params.model_steer_inertia, 1.0, params.encoder_counts,
                                             params.timing, params.rate_filter, params.is_ideal)
        own = pack(D, torque_limit=params.torque_limit, gear_ratio=params.gear.ratio,
                   gear_efficiency=params.gear.efficiency, half_backlash=0.5 * params.gear.backlash,
                   free_inertia=params.gear.ratio**2 * max(params.motor.rotor_inertia, 1e-9))
        self._p = np.concatenate([common, own])
        self._P, _ = pack_parts(PARAM_PARTS, unit=self._p, motor=params.motor.array(dt))
        self.reset()

    def reset(self, angle: float = 0.0) -> None:
        gap = np.array([0.5 * self.params.gear.backlash, 0.0])
        self._rest_at(angle, Z, STATE_PARTS, motor=new_motor_state(), gap=gap)

    def step(self, rider_torque: float, required_torque: float) -> float:
        return float(dc_motor_step(self._P, self._S, rider_torque, required_torque))

    @property
    def emulated_inertia(self) -> float:
        return self.params.total_inertia


@dataclass(frozen=True, slots=True)
class SteerTorqueParts:
    """The steer torque of Yin & Yin eq. 28 split as the Whipple model's second row [N·m]:
    steering (inertial, ``M₂·q̈``), gyroscopic (``v·C1₂·q̇``), gravitational (``g·K0₂·q``)
    and road reaction (``v²·K2₂·q``); ``total`` is their sum, ``T_req``."""

    steering: float
    gyroscopic: float
    gravitational: float
    road_reaction: float

    @property
    def total(self) -> float:
        return self.steering + self.gyroscopic + self.gravitational + self.road_reaction


class Eq28Decomposition:
    """Splits the required steer torque of a Whipple bicycle into the parts of eq. 28."""

    def __init__(self, params: WhippleParams) -> None:
        mass, c1, k0, k2 = canonical_matrices(params)
        self.m2 = mass[1].copy()
        self.c2 = c1[1].copy()
        self.k0 = params.g * k0[1]
        self.k2 = k2[1].copy()

    @property
    def steer_inertia(self) -> float:
        """m22 [kg·m²], the model's steer inertia (for ``model_steer_inertia``)."""
        return float(self.m2[1])

    def parts(self, lean: float, steer: float, lean_rate: float, steer_rate: float,
              lean_accel: float, steer_accel: float, v: float) -> SteerTorqueParts:
        """The parts at state (φ, δ, φ̇, δ̇, φ̈, δ̈) [rad, rad/s, rad/s²] and speed ``v`` [m/s]."""
        return SteerTorqueParts(
            steering=float(self.m2[0] * lean_accel + self.m2[1] * steer_accel),
            gyroscopic=float(v * (self.c2[0] * lean_rate + self.c2[1] * steer_rate)),
            gravitational=float(self.k0[0] * lean + self.k0[1] * steer),
            road_reaction=float(v * v * (self.k2[0] * lean + self.k2[1] * steer)))
