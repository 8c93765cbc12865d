"""``passive_spring``: the Hank simulator's handlebar, a centring spring and a potentiometer.

Powell, Stroh & Thomas 2018 (§3.3): a wheel stabiliser (Velo Orange) returns the fork to
straight ahead and a potentiometer measures the steer angle, read by the microcontroller
every 21 ms and passed to the rendering computer 20 ms later (§4.3). Nothing is actuated:
the rider feels the spring, the damping and the bar's inertia, whatever the model asks.
The stabiliser's stiffness and the damping are assumed (not published).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from bikesim.foundation.jit import kernel
from bikesim.foundation.layout import SCALAR, numbered, offsets, pack, size
from bikesim.rig.devices.timing import RigTiming
from bikesim.rig.fidelity import accumulate
from bikesim.rig.handlebars.base import OUT, C, HandlebarUnit, Y
from bikesim.rig.handlebars.sensing import common_array, controller_due, render_command, sense
from bikesim.rig.packing import UnitAndDelay, UnitOnly, out_part, pack_parts, part, stats_part
from bikesim.rig.unit import check_unit_params, senses_exactly, with_exact_sensing

FloatArray = npt.NDArray[np.float64]

HANK_POT_COUNTS = 1365
"""Counts per steer revolution of the potentiometer: the Arduino Uno's 10-bit converter over a
270° potentiometer (assumed; Powell et al. name no potentiometer)."""


@dataclass(frozen=True, slots=True)
class PassiveSpringParams:
    """bar_inertia [kg·m²] (Moore 2012: about 0.13 kg·m² for a front assembly), bar_damping
    [N·m·s/rad] and stiffness [N·m/rad] of the stabiliser (assumed), sensor counts per
    revolution, model_steer_inertia m22 [kg·m²] (for the report) and the timing."""

    bar_inertia: float = 0.13
    bar_damping: float = 0.8
    stiffness: float = 3.0
    encoder_counts: int = HANK_POT_COUNTS
    model_steer_inertia: float = 0.0
    timing: RigTiming = field(default_factory=lambda: RigTiming(loop_period=0.021, latency=0.020))

    def __post_init__(self) -> None:
        check_unit_params(self, positive=("bar_inertia",),
                          non_negative=("bar_damping", "stiffness", "model_steer_inertia"))

    @property
    def torque_limit(self) -> float:
        """N·m: the bar is not actuated."""
        return 0.0

    def ideal(self) -> PassiveSpringParams:
        return with_exact_sensing(self)

    @property
    def is_ideal(self) -> bool:
        return senses_exactly(self)


class _Params(NamedTuple):
    """The sprung bar's own parameters, after the common part :data:`C`."""

    stiffness: int = SCALAR  # [N·m/rad]


K = offsets(_Params, start=size(C))
PARAM_PARTS = numbered(UnitOnly)
STATE_PARTS = numbered(UnitAndDelay)


@kernel
def passive_tick(p: FloatArray, s: FloatArray, delay: FloatArray, out: FloatArray, stats: FloatArray,
                 rider_torque: float, required: float) -> float:
    """One tick of the sprung handlebar; returns the steer angle [rad] the model receives."""
    dt, inertia, damping = p[C.dt], p[C.inertia], p[C.damping]
    if controller_due(p, s):
        s[Y.command] = render_command(p, s, required)  # what an active unit would add (for the report)
    rate = s[Y.rate]
    spring = -p[K.stiffness] * s[Y.angle]
    s[Y.rate] = rate + dt * (rider_torque + spring - damping * rate) / inertia
    s[Y.angle] += dt * s[Y.rate]
    angle = sense(p, s, out, delay, rate, required)
    out[OUT.desired_torque] = s[Y.command]
    out[OUT.rendered_torque] = spring
    accumulate(stats, s[Y.command], spring, 0.0, 0.0)
    return angle


@kernel
def passive_step(P: FloatArray, S: FloatArray, rider_torque: float, required: float) -> float:
    """:func:`passive_tick` on packed buffers (one call per tick)."""
    return passive_tick(part(P, PARAM_PARTS.unit), part(S, STATE_PARTS.unit), part(S, STATE_PARTS.delay),
                        out_part(S, STATE_PARTS), stats_part(S, STATE_PARTS), rider_torque, required)


class PassiveSpringHandlebar(HandlebarUnit):
    """Hank's sprung, measured-only handlebar at ticks of ``dt`` [s]."""

    kind = "passive_spring"
    params: PassiveSpringParams

    def __init__(self, params: PassiveSpringParams, dt: float) -> None:
        super().__init__(dt)
        self.params = params
        common, self._latency = common_array(dt, params.bar_inertia, params.bar_damping,
                                             params.model_steer_inertia, 0.0, params.encoder_counts,
                                             params.timing, 40.0, params.is_ideal)
        self._p = np.concatenate([common, pack(K, stiffness=params.stiffness)])
        self._P, _ = pack_parts(PARAM_PARTS, unit=self._p)
        self.reset()

    def reset(self, angle: float = 0.0) -> None:
        self._rest_at(angle, Y, STATE_PARTS)

    def step(self, rider_torque: float, required_torque: float) -> float:
        return float(passive_step(self._P, self._S, rider_torque, required_torque))

    @property
    def emulated_inertia(self) -> float:
        return self.params.bar_inertia
