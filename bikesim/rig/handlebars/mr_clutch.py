"""``mr_clutch``: the KAIST handlebar, a motor and an MR clutch in series.

Kwon et al., "KAIST Interactive Bicycle Simulator", Proc. IEEE ICRA 2001, §3: a brushless
DC motor drives the handlebars through an MR clutch. For an active torque the motor runs
and the clutch passes its torque; for a passive one the motor is stopped and the clutch is
a damper; in both the clutch's coil current sets the magnitude. Design goals: about 5 N·m
and a control frequency up to 2 Hz (here the coil's time constant, 1/(2π·2 Hz)).

The clutch passes ``τ_y·sign(ω_motor − δ̇)`` (plus its viscous part) and sticks below the
yield torque, so the motor runs at the bar's speed plus a slip speed in the direction of
the torque wanted (active) or stands still when the torque wanted opposes the bar's
motion (passive). The motor's speed loop is first order; its values, like the clutch's
constants, are assumed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from bikesim.foundation.jit import kernel
from bikesim.foundation.layout import SCALAR, numbered, offsets, pack, size
from bikesim.rig.devices.mr import QP, MRParams, coil_step, dissipative_step, yield_torque
from bikesim.rig.devices.timing import RigTiming
from bikesim.rig.fidelity import accumulate
from bikesim.rig.handlebars.base import OUT, C, HandlebarUnit, Y
from bikesim.rig.handlebars.sensing import common_array, controller_due, render_command, sense
from bikesim.rig.packing import UnitAndDelay, out_part, pack_parts, part, stats_part
from bikesim.rig.unit import check_unit_params, senses_exactly, with_exact_sensing

FloatArray = npt.NDArray[np.float64]

KAIST_HANDLEBAR_TORQUE = 5.0
"""N·m, Kwon et al. 2001 §3.2 ("the maximum dissipated torque is approximately 5Nm")."""

KAIST_HANDLEBAR_BANDWIDTH = 2.0
"""Hz, Kwon et al. 2001 §3.2 ("control frequency is up to 2Hz")."""

KAIST_CLUTCH = MRParams(yield_per_amp=2.5, max_yield=KAIST_HANDLEBAR_TORQUE, off_yield=0.01,
                        viscous=0.005, coil_current_limit=2.0,
                        coil_time_constant=1.0 / (2.0 * math.pi * KAIST_HANDLEBAR_BANDWIDTH))


@dataclass(frozen=True, slots=True)
class MRClutchHandlebarParams:
    """bar_inertia [kg·m²] and bar_damping [N·m·s/rad] at the steer axis, the clutch, the
    motor's slip_speed [rad/s] over the bar and motor_bandwidth [Hz] of its speed loop,
    still_rate [rad/s] (below it the bar counts as still, and a torque is made actively),
    encoder_counts per steer revolution (0: exact), rate_filter [Hz], model_steer_inertia
    m22 [kg·m²] and the timing."""

    bar_inertia: float = 0.12
    bar_damping: float = 0.05
    clutch: MRParams = field(default=KAIST_CLUTCH)
    slip_speed: float = 3.0
    motor_bandwidth: float = 20.0
    still_rate: float = 0.05
    encoder_counts: int = 65_536
    rate_filter: float = 40.0
    model_steer_inertia: float = 0.0
    timing: RigTiming = field(default_factory=RigTiming)

    def __post_init__(self) -> None:
        check_unit_params(self, positive=("bar_inertia", "slip_speed", "motor_bandwidth", "rate_filter"),
                          non_negative=("bar_damping", "model_steer_inertia", "still_rate"))

    @property
    def torque_limit(self) -> float:
        return self.clutch.max_yield

    def ideal(self) -> MRClutchHandlebarParams:
        return with_exact_sensing(
            self, clutch=replace(self.clutch, coil_time_constant=0.0, off_yield=0.0, viscous=0.0))

    @property
    def is_ideal(self) -> bool:
        return senses_exactly(self) and self.clutch.coil_time_constant == 0


class _Params(NamedTuple):
    """The MR-clutch bar's own parameters, after the common part :data:`C`."""

    slip_speed: int = SCALAR    # [rad/s]
    motor_decay: int = SCALAR   # the motor speed loop's decay per tick [-]
    still_rate: int = SCALAR    # [rad/s]


class _State(NamedTuple):
    """The MR-clutch bar's own state, after the common part :data:`Y`."""

    motor_speed: int = SCALAR   # [rad/s]
    coil_current: int = SCALAR  # [A]
    mode: int = SCALAR          # 1 active, −1 passive, 0 not yet either
    target_speed: int = SCALAR  # the motor's [rad/s]


class _ParamParts(NamedTuple):
    unit: int
    clutch: int


M = offsets(_Params, start=size(C))
Z = offsets(_State, start=size(Y))
PARAM_PARTS = numbered(_ParamParts)
STATE_PARTS = numbered(UnitAndDelay)


@kernel
def mr_clutch_tick(p: FloatArray, s: FloatArray, qp: FloatArray, delay: FloatArray, out: FloatArray,
                   stats: FloatArray, rider_torque: float, required: float) -> float:
    """One tick of the MR-clutch handlebar; returns the steer angle [rad] the model receives."""
    dt, inertia, damping = p[C.dt], p[C.inertia], p[C.damping]
    limit = qp[QP.max_yield]
    if controller_due(p, s):
        cmd = render_command(p, s, required)
        s[Y.command] = cmd
        wanted = min(max(cmd, -limit), limit)
        rate = s[Y.rate] if p[C.ideal] != 0.0 else s[Y.filtered_rate]
        # With nothing to render (wanted 0) the motor keeps what it was doing (at the start:
        # stands still). Sent ahead in the direction of no torque, its clutch's residual
        # (coil-off) yield would drag a resting bar away.
        if wanted * rate < 0.0 and abs(rate) > p[M.still_rate]:
            s[Z.mode] = -1.0  # passive: motor stopped, the clutch a damper
            s[Z.target_speed] = 0.0
        elif wanted != 0.0:
            s[Z.mode] = 1.0  # active: the motor runs ahead of the bar in the torque's direction
            s[Z.target_speed] = rate + math.copysign(p[M.slip_speed], wanted)
    magnitude = min(abs(s[Y.command]), limit)
    s[Z.coil_current] = coil_step(qp, s[Z.coil_current], magnitude)
    tau_y = yield_torque(qp, s[Z.coil_current])
    if p[C.ideal] != 0.0:
        s[Z.motor_speed] = s[Z.target_speed]
    else:
        lag = (s[Z.motor_speed] - s[Z.target_speed]) * p[M.motor_decay]
        s[Z.motor_speed] = s[Z.target_speed] + (lag if abs(lag) > 1e-200 else 0.0)
    rate = s[Y.rate]
    w_free = rate + dt * (rider_torque - damping * rate) / inertia
    w_motor = s[Z.motor_speed]
    rel = dissipative_step(w_free - w_motor, tau_y, qp[QP.viscous], inertia, dt)
    s[Y.rate] = rel + w_motor
    tau = inertia * (s[Y.rate] - w_free) / dt
    s[Y.angle] += dt * s[Y.rate]
    angle = sense(p, s, out, delay, rate, required)
    cmd = s[Y.command]
    saturated = 1.0 if abs(cmd) > limit else 0.0
    out[OUT.desired_torque] = cmd
    out[OUT.rendered_torque] = tau
    out[OUT.coil_current] = s[Z.coil_current]
    out[OUT.mode] = s[Z.mode]
    out[OUT.saturated] = saturated
    accumulate(stats, cmd, tau, saturated, 0.0)
    return angle


@kernel
def mr_clutch_step(P: FloatArray, S: FloatArray, rider_torque: float, required: float) -> float:
    """:func:`mr_clutch_tick` on packed buffers (one call per tick)."""
    return mr_clutch_tick(part(P, PARAM_PARTS.unit), part(S, STATE_PARTS.unit), part(P, PARAM_PARTS.clutch),
                          part(S, STATE_PARTS.delay), out_part(S, STATE_PARTS), stats_part(S, STATE_PARTS),
                          rider_torque, required)


class MRClutchHandlebar(HandlebarUnit):
    """The KAIST MR-clutch handlebar at ticks of ``dt`` [s]."""

    kind = "mr_clutch"
    params: MRClutchHandlebarParams

    def __init__(self, params: MRClutchHandlebarParams, dt: float) -> None:
        super().__init__(dt)
        self.params = params
        common, self._latency = common_array(dt, params.bar_inertia, params.bar_damping,
                                             params.model_steer_inertia, 1.0, params.encoder_counts,
                                             params.timing, params.rate_filter, params.is_ideal)
        decay = math.exp(-2.0 * math.pi * params.motor_bandwidth * dt)
        own = pack(M, slip_speed=params.slip_speed, motor_decay=decay, still_rate=params.still_rate)
        self._p = np.concatenate([common, own])
        self._P, _ = pack_parts(PARAM_PARTS, unit=self._p, clutch=params.clutch.array(dt))
        self.reset()

    def reset(self, angle: float = 0.0) -> None:
        self._rest_at(angle, Z, STATE_PARTS)

    def step(self, rider_torque: float, required_torque: float) -> float:
        return float(mr_clutch_step(self._P, self._S, rider_torque, required_torque))

    @property
    def emulated_inertia(self) -> float:
        return self.params.bar_inertia
