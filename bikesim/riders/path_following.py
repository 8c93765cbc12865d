"""Path following for the synthetic bicycle rider: steady-turn feedforward, LQR feedback, LQ preview.

The rider balances the linearised Whipple bicycle (Meijaard, Papadopoulos, Ruina &
Schwab 2007, doi:10.1098/rspa.2007.1857) and keeps its rear contact on a reference
path. Nothing here is tuned: every number follows from the model and from the
balance controller's weights (:mod:`bikesim.riders.steering`).

1. **Steady turn (feedforward).** On a path of curvature κ at speed v the rear
   frame must yaw at ``ψ̇ = v·κ``; with ``ψ̇ = v·δ·cos λ / w`` (steady, δ̇ = 0) the
   steer is ``δ_ss = κ·w / cos λ``. A steady turn of the linear model has
   constant lean and steer, so M·q̈ and v·C1·q̇ vanish and only the stiffness
   acts: ``(g·K0 + v²·K2)·[φ_ss, δ_ss]ᵀ = [0, T_ss]ᵀ``. The first row gives the
   lean, the second the steer torque that holds the turn
   (:class:`WhippleSteadyTurn`).
2. **Feedback.** In the path's error coordinates ``z = [φ, δ, φ̇, δ̇, ψ_e, e]``
   (heading error and lateral offset of the rear contact, positive to the right)
   the steady turn is the equilibrium ``z_ss = [φ_ss, δ_ss, 0, 0, 0, 0]`` under
   ``T_ss``. The rider applies ``T = T_ss − K(v)·(z − z_ss) + T_preview`` with the
   speed-scheduled LQR gains K(v) of :func:`bikesim.riders.steering.design_schedule`,
   saturated at the schedule's torque limit as
   :meth:`~bikesim.riders.steering.SteeringSchedule.steer_torque` is.
3. **Preview.** A bicycle must countersteer to lean into a turn, so it has to
   start before the curvature changes. Sampled at the control period T with the
   reference held, ``x = z − z_ss(κ_k)`` obeys
   ``x_{k+1} = A_d·x_k + B_d·u_k − E·Δκ_k`` with ``E = ∂z_ss/∂κ`` and
   ``Δκ_k = κ_{k+1} − κ_k`` the change of curvature over the next step, known from
   the path ahead. For the balance controller's own quadratic cost the optimal
   control with N steps of preview is (discrete LQ preview: M. Tomizuka & D. E.
   Whitney, "Optimal discrete finite preview problems", J. Dyn. Sys. Meas. Control
   97(4), 1975; for the bicycle, R. S. Sharp, "Optimal stabilization and
   path-following controls for a bicycle", Proc. IMechE C 221(4), 2007)
   ``u_k = −K·x_k + Σ_j K_j·Δκ_{k+j}``, ``K_j = (R + B_dᵀPB_d)⁻¹·B_dᵀ·(A_cᵀ)ʲ·P·E``,
   where ``A_c = A_d − B_d·K`` and P is the cost matrix of the schedule's K
   (``P = A_cᵀPA_c + Q + KᵀRK``). The preview weights decay as the closed loop does;
   beyond the horizon they are negligible.

In a steady turn Δκ = 0 and z = z_ss, so the feedback and the preview are both
zero and the torque is the Whipple steady-turn torque.

Axes: the path's ground frame has x forward, y to the right (the paper's axes seen
from above); headings are positive to the right (clockwise from above), curvature
> 0 turning right. These are the conventions of the reference paths in
:mod:`bikesim.vehicles.motorcycle_lateral` (:class:`~bikesim.vehicles.motorcycle_lateral.Path`,
``CirclePath``, ``CosineLaneChange``), which this rider follows as well as its own
:class:`StraightPath` and :class:`ArcAfterStraight`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
import numpy.typing as npt
import scipy.linalg

from bikesim.errors import BikesimError, InputError
from bikesim.riders.steering import (
    SteeringLimits,
    SteeringSchedule,
    augmented_matrices,
    design_schedule,
    zero_order_hold,
)
from bikesim.vehicles.lateral import LateralState
from bikesim.vehicles.motorcycle_lateral import Path
from bikesim.vehicles.whipple import WhippleParams, canonical_matrices

FloatArray = npt.NDArray[np.float64]

GroundPose = tuple[float, float, float]
"""``(x, y, ψ)`` of the rear contact point in the path's ground frame: x forward and y to
the right [m], heading ψ [rad] positive to the right (clockwise seen from above)."""

DEFAULT_PREVIEW_TIME = 2.0  # s, look-ahead of the preview; the weights have decayed well before
_GAIN_CHECK = 1e-6  # relative: the schedule's K must be the optimum of the weights used here


# ---------------------------------------------------------------------------------------------
# The steady turn of the linear Whipple model.


@dataclass(frozen=True, slots=True)
class SteadyTurn:
    """A steady turn of the linear Whipple model: lean φ_ss [rad], steer δ_ss [rad] and the
    steer torque T_ss [N·m] that holds it (Meijaard et al. 2007, canonical equation with
    q̇ = q̈ = 0). Positive to the right."""

    lean: float
    steer: float
    torque: float


@dataclass(frozen=True, slots=True)
class WhippleSteadyTurn:
    """The stiffness ``g·K0`` [N·m/rad] and ``K2`` [kg] of the canonical equation and the
    kinematic steer per curvature ``w / cos λ`` [rad·m], for steady turns at any speed.

    Meijaard et al. (2007), doi:10.1098/rspa.2007.1857: ``(g·K0 + v²·K2)·[φ, δ]ᵀ = [0, T_δ]ᵀ``
    with ``δ = κ·w / cos λ`` (the rear frame's yaw rate ``v·δ·cos λ / w`` equals ``v·κ``).
    """

    gravity_stiffness: tuple[float, float, float, float]  # g·K0, row by row [N·m/rad]
    speed_stiffness: tuple[float, float, float, float]  # K2, row by row [kg]; ×v² gives N·m/rad
    steer_per_curvature: float  # w / cos λ [rad·m]

    @classmethod
    def from_params(cls, params: WhippleParams) -> WhippleSteadyTurn:
        """The coefficients of one bicycle (Meijaard et al. 2007, Appendix A)."""
        _, _, k0, k2 = canonical_matrices(params)
        g_k0 = params.g * k0
        return cls((float(g_k0[0, 0]), float(g_k0[0, 1]), float(g_k0[1, 0]), float(g_k0[1, 1])),
                   (float(k2[0, 0]), float(k2[0, 1]), float(k2[1, 0]), float(k2[1, 1])),
                   params.w / math.cos(params.lam))

    def lean_per_steer(self, v: float) -> float:
        """φ_ss / δ_ss [-] at speed ``v`` [m/s], from the lean row."""
        g11, g12, _, _ = self.gravity_stiffness
        k11, k12, _, _ = self.speed_stiffness
        v2 = v * v
        # g·K0₁₁ = g·mT·zT < 0 whenever the centre of mass is above the ground: never zero.
        return -(g12 + v2 * k12) / (g11 + v2 * k11)

    def at(self, v: float, curvature: float) -> SteadyTurn:
        """The steady turn of curvature ``curvature`` [1/m] (> 0: right) at speed ``v`` [m/s]."""
        _, _, g21, g22 = self.gravity_stiffness
        _, _, k21, k22 = self.speed_stiffness
        v2 = v * v
        steer = self.steer_per_curvature * curvature
        lean = self.lean_per_steer(v) * steer
        torque = (g21 + v2 * k21) * lean + (g22 + v2 * k22) * steer
        return SteadyTurn(lean, steer, torque)


def steady_turn(params: WhippleParams, v: float, curvature: float) -> SteadyTurn:
    """The linear Whipple model's steady turn of ``curvature`` [1/m] at ``v`` [m/s]."""
    return WhippleSteadyTurn.from_params(params).at(v, curvature)


# ---------------------------------------------------------------------------------------------
# Design: the balance schedule plus the preview weights of the same cost.


@dataclass(frozen=True, slots=True)
class PathFollowingDesign:
    """Everything the path-following rider needs, derived by :func:`design_path_follower`.

    ``preview_gains[i][j]`` is K_j at ``schedule.speeds[i]`` [N·m per 1/m of curvature
    change between preview samples j and j + 1, taken j control periods ahead].
    """

    schedule: SteeringSchedule
    turn: WhippleSteadyTurn
    preview_gains: tuple[tuple[float, ...], ...]

    @property
    def period(self) -> float:
        """Control period [s] (zero-order hold)."""
        return self.schedule.period

    @property
    def preview_steps(self) -> int:
        """Number of previewed curvature changes (control periods ahead)."""
        return len(self.preview_gains[0])


def _weights(limits: SteeringLimits) -> tuple[FloatArray, FloatArray]:
    # Bryson's rule exactly as design_schedule builds it; _GAIN_CHECK catches any drift.
    q = np.diag([1 / limits.lean**2, 1 / limits.steer**2, 1 / limits.lean_rate**2,
                 1 / limits.steer_rate**2, 1 / limits.heading**2, 1 / limits.offset**2])
    r = np.array([[1 / limits.steer_torque**2]])
    return q, r


def _preview_row(params: WhippleParams, turn: WhippleSteadyTurn, v: float, gain: tuple[float, ...],
                 period: float, q: FloatArray, r: FloatArray, steps: int) -> tuple[float, ...]:
    ad, bd = zero_order_hold(*augmented_matrices(params, v), period)
    k = np.array([gain])
    closed = ad - bd @ k
    # The cost of the schedule's own K: P = A_cᵀ P A_c + Q + Kᵀ R K.
    p = scipy.linalg.solve_discrete_lyapunov(closed.T, q + k.T @ r @ k)
    scale = r + bd.T @ p @ bd
    optimal = np.linalg.solve(scale, bd.T @ p @ ad)
    if not np.allclose(optimal, k, rtol=_GAIN_CHECK, atol=_GAIN_CHECK * float(np.abs(k).max())):
        raise BikesimError(f"the balance gains at {v} m/s are not the optimum of the path-following "
                           "weights; the two designs have drifted apart")
    # E = ∂z_ss/∂κ: only lean and steer of the steady turn depend on the curvature.
    e = np.zeros(6)
    e[1] = turn.steer_per_curvature
    e[0] = turn.lean_per_steer(v) * e[1]
    # x_{k+1} = A_d x + B_d u − E Δκ_k, so u_k = −K x + Σ_j K_j Δκ_{k+j} with
    # K_j = (R + BᵀPB)⁻¹ Bᵀ (A_cᵀ)ʲ P E.
    row = np.linalg.solve(scale, bd.T)[0]
    vector = p @ e
    out = []
    for _ in range(steps):
        out.append(float(row @ vector))
        vector = closed.T @ vector
    return tuple(out)


def design_path_follower(params: WhippleParams, period: float, *,
                         limits: SteeringLimits | None = None, engage_speed: float = 1.0,
                         max_speed: float = 12.0, speed_step: float = 0.25,
                         preview_time: float = DEFAULT_PREVIEW_TIME) -> PathFollowingDesign:
    """Derive the path-following rider for a bicycle and a control period ``period`` [s].

    The feedback is :func:`~bikesim.riders.steering.design_schedule` with the same
    arguments; the preview weights over ``preview_time`` [s] are the LQ-optimal ones
    for that schedule's cost, on the same speed grid [m/s].
    """
    for name, value in (("period", period), ("preview_time", preview_time)):
        if isinstance(value, bool) or not isinstance(value, int | float) \
                or not (math.isfinite(value) and value > 0):
            raise InputError("must be a finite number > 0 (s)", field=name, value=value,
                             has_value=True)
    limits = limits or SteeringLimits()
    schedule = design_schedule(params, period, limits=limits, engage_speed=engage_speed,
                               max_speed=max_speed, speed_step=speed_step)
    turn = WhippleSteadyTurn.from_params(params)
    q, r = _weights(limits)
    steps = max(1, round(preview_time / period))
    rows = tuple(_preview_row(params, turn, v, gain, period, q, r, steps)
                 for v, gain in zip(schedule.speeds, schedule.gains, strict=True))
    return PathFollowingDesign(schedule, turn, rows)


# ---------------------------------------------------------------------------------------------
# The rider.


@dataclass(frozen=True, slots=True)
class SteerCommand:
    """One control period's steer torque and how it was made, SI units.

    ``torque`` [N·m] is ``feedforward + feedback + preview`` saturated at the rider's torque
    limit; ``reference`` is the steady turn for ``curvature`` [1/m] at the rider's
    position; ``s`` [m] is the arc length there, ``offset`` [m] and ``heading_error`` [rad]
    the rear contact's errors from the path (positive to the right).
    """

    torque: float
    feedforward: float
    feedback: float
    preview: float
    reference: SteadyTurn
    curvature: float
    s: float
    offset: float
    heading_error: float


class PathFollower:
    """A synthetic rider that balances the Whipple bicycle and follows ``path``.

    Pure: the command depends only on the lateral state, the rear contact's pose in the
    path's ground frame and the forward speed. Gains are interpolated in speed, so the
    speed may change from one call to the next. Below ``design.schedule.engage_speed``
    the caller holds the bicycle upright instead (as the balance rider does).
    """

    __slots__ = ("_grid", "_offsets", "_preview", "design", "path")

    def __init__(self, design: PathFollowingDesign, path: Path) -> None:
        self.design = design
        self.path = path
        self._preview = np.asarray(design.preview_gains, dtype=np.float64)
        self._grid = design.schedule.speeds
        # Preview samples 0…N: here and N control periods ahead.
        self._offsets = design.period * np.arange(design.preview_steps + 1, dtype=np.float64)

    def _preview_gain(self, v: float) -> FloatArray:
        # The same interpolation, and holding beyond the grid, as SteeringSchedule.gain.
        speeds = self._grid
        if v <= speeds[0]:
            return np.asarray(self._preview[0], dtype=np.float64)
        if v >= speeds[-1]:
            return np.asarray(self._preview[-1], dtype=np.float64)
        step = speeds[1] - speeds[0]
        index = min(int((v - speeds[0]) / step), len(speeds) - 2)
        fraction = (v - speeds[index]) / step
        low, high = self._preview[index], self._preview[index + 1]
        return np.asarray(low + fraction * (high - low), dtype=np.float64)

    def command(self, state: LateralState, pose: GroundPose, v: float) -> SteerCommand:
        """The steer torque for this control period and its parts (see :class:`SteerCommand`)."""
        design = self.design
        s, offset, heading_error = self.path.frenet(*pose)
        ahead = np.asarray(self.path.curvature(s + max(v, 0.0) * self._offsets), dtype=np.float64)
        curvature = float(ahead[0])
        reference = design.turn.at(v, curvature)
        lean, steer, lean_rate, steer_rate = state
        error = (lean - reference.lean, steer - reference.steer, lean_rate, steer_rate,
                 heading_error, offset)
        gain = design.schedule.gain(v)
        feedback = -sum(k * z for k, z in zip(gain, error, strict=True))
        preview = float(self._preview_gain(v) @ np.diff(ahead))
        limit = design.schedule.torque_limit
        total = reference.torque + feedback + preview
        return SteerCommand(torque=max(-limit, min(limit, total)), feedforward=reference.torque,
                            feedback=feedback, preview=preview, reference=reference,
                            curvature=curvature, s=s, offset=offset, heading_error=heading_error)

    def steer_torque(self, state: LateralState, pose: GroundPose, v: float) -> float:
        """T_δ [N·m] for this control period, saturated at the rider's torque limit."""
        return self.command(state, pose, v).torque


# ---------------------------------------------------------------------------------------------
# Reference paths of the bicycle's own (the motorcycle's CosineLaneChange fits as it is).


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


@dataclass(frozen=True, slots=True)
class StraightPath:
    """The x axis of the ground frame, from x = 0 onwards (and behind it)."""

    def frenet(self, x: float, y: float, heading: float) -> tuple[float, float, float]:
        """(s [m], lateral offset [m], heading error [rad]), positive to the right."""
        return x, y, _wrap(heading)

    def curvature(self, s: FloatArray) -> FloatArray:
        """Zero [1/m] everywhere."""
        return np.zeros(np.shape(s))


@dataclass(frozen=True, slots=True)
class ArcAfterStraight:
    """Straight along x for ``approach`` [m], then one lap of a circle of ``radius`` [m].

    The arc is tangent to the straight where it begins; ``direction`` says which way it
    turns (right: curvature +1/radius, towards +y).
    """

    radius: float
    approach: float = 0.0
    direction: Literal["right", "left"] = "right"

    def __post_init__(self) -> None:
        if not (math.isfinite(self.radius) and self.radius > 0):
            raise InputError("must be > 0 (m)", field="radius", value=self.radius, has_value=True)
        if not (math.isfinite(self.approach) and self.approach >= 0):
            raise InputError("must be >= 0 (m)", field="approach", value=self.approach,
                             has_value=True)
        if self.direction not in ("right", "left"):
            raise InputError("must be 'right' or 'left'", field="direction", value=self.direction,
                             has_value=True)

    @property
    def _sign(self) -> float:
        return 1.0 if self.direction == "right" else -1.0

    def frenet(self, x: float, y: float, heading: float) -> tuple[float, float, float]:
        """(s [m], lateral offset [m], heading error [rad]), positive to the right."""
        sign, radius = self._sign, self.radius
        side = sign * y  # towards the centre
        # The straight owns the half-plane behind the arc's start, except beyond the
        # centre, where the second half of the lap lies.
        if x <= self.approach and side <= radius:
            return x, y, _wrap(heading)
        dx, dy = x - self.approach, side - radius  # from the centre, y mirrored to turn right
        turned = math.atan2(dx, -dy) % (2.0 * math.pi)  # angle swept from the arc's start
        lateral = sign * (radius - math.hypot(dx, dy))
        return self.approach + radius * turned, lateral, _wrap(heading - sign * turned)

    def curvature(self, s: FloatArray) -> FloatArray:
        """0 [1/m] on the straight, ±1/radius on the arc."""
        sa = np.asarray(s, dtype=np.float64)
        return np.asarray(np.where(sa < self.approach, 0.0, self._sign / self.radius),
                          dtype=np.float64)
