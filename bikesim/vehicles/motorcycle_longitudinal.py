"""Motorcycle longitudinal dynamics: wheels, tyres, engine, clutch and gearbox (SI units).

Arioui et al. (2010), "Mechatronics, design, and modeling of a motorcycle
riding simulator", IEEE/ASME Trans. Mechatronics, doi:10.1109/TMECH.2009.2035499,
eq. 36::

    −F_tf·R_f − τ_bf − M_rf = I_wf·θ̈_wf          front wheel
    τ_d − F_tr·R_r − τ_br − M_rr = I_wr·θ̈_wr      rear wheel
    F_tr + F_tf − F_a − F_g = m·a_x                vehicle

with the tractive forces ``F_t`` of the tyres, the brake torques ``τ_b``, the
rolling-resistance torques ``M_r = C_rr·N·R``, the aerodynamic drag
``F_a = ½ρ·CdA·v²``, the grade force ``F_g = m·g·sin θ`` and the driving torque
``τ_d`` that the engine, through the clutch and the gearbox, puts on the rear
wheel. The wheel spins θ̇ are ``front_wheel_speed`` and ``rear_wheel_speed``
[rad/s]; the vehicle speed is ``speed`` [m/s].

- **Tyres** (our choice; eq. 36 leaves it open): linear in the slip with
  saturation, ``F_t = clip(C_κ·N·κ, −μN, μN)`` with
  ``κ = (ωR − v)/max(v, ωR, v_floor)``. Below ``v_floor`` the force follows the
  slip velocity ``ωR − v``, which keeps the model finite at standstill. The
  normal loads ``N`` are static: eq. 36 has no pitch, so no load transfer.
- **Engine**: a torque table over throttle [0..1] and engine speed, read
  bilinearly (:class:`EngineMap`); an idle governor opens the throttle when the
  engine slows below its idle speed; at rest (0 rpm) the engine gives no torque,
  so a stalled engine stays stalled unless the clutch turns it.
- **Clutch**: a friction clutch with engagement ``c`` [0..1] (1: lever released)
  that transmits at most ``c·clutch_capacity``. Slipping, it transmits that
  capacity against the slip; when the slip vanishes and the torque that the
  locked drivetrain needs is within the capacity it locks, and while locked the
  engine speed *is* the gearbox input speed (it is set from the rear wheel, not
  integrated separately). It unlocks when the needed torque exceeds the
  capacity, and at every gear change.
- **Gearbox**: ``gear_ratios`` (engine revolutions per gearbox output
  revolution, the primary reduction included) and ``final_drive_ratio``; gear 0
  is neutral.
- **Friction**: brakes and rolling resistance only ever stop a wheel; the
  motorcycle never rolls backwards (the rider holds it, as the bicycle's
  convention), and engine and wheels never turn backwards. With both wheels
  held, a motorcycle slower than 0.1 mm/s is at rest.

Integration: the tyres make the wheel spins stiff near standstill (a time
constant ``I·v/(C_κ·N·R²)`` well below 1 ms), so the wheels and the vehicle are
advanced by the linearly implicit Euler method, which is stable and does not
overshoot there; the engine, which is not stiff, by Heun's method. Brake,
clutch and rolling-resistance torques are held over a step.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, fields
from typing import Any, NamedTuple

import numpy as np

from bikesim.errors import InputError
from bikesim.foundation.jit import kernel, larger, smaller
from bikesim.foundation.layout import SCALAR, FloatArray, offsets, pack
from bikesim.vehicles.parameters import require_non_negative, require_positive, with_overrides

STANDARD_GRAVITY = 9.81  # m/s²
RPM = 2.0 * math.pi / 60.0  # rad/s per rev/min
_REST_SPEED = 1e-4  # m/s: with both wheels held, slower than this is at rest


def _finite(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise InputError("must be a number", field=name, value=value, has_value=True)
    if not math.isfinite(value):
        raise InputError("must be finite", field=name, value=value, has_value=True)
    return float(value)


def _increasing(name: str, values: tuple[float, ...]) -> None:
    for value in values:
        _finite(name, value)
    if len(values) < 2 or any(b <= a for a, b in itertools.pairwise(values)):
        raise InputError("must be at least two strictly increasing values", field=name,
                         value=values, has_value=True)


@dataclass(frozen=True, slots=True)
class EngineMap:
    """Engine torque [N·m] over throttle [0..1] and engine speed [rev/min], read bilinearly.

    ``torque[i][j]`` is the torque at ``throttles[i]`` and ``speeds_rpm[j]``;
    outside the table the nearest edge holds. The first speed must be 0 rpm
    with zero torque (a stopped engine gives nothing).
    """

    speeds_rpm: tuple[float, ...]
    throttles: tuple[float, ...]
    torque: tuple[tuple[float, ...], ...]

    def __post_init__(self) -> None:
        _increasing("speeds_rpm", self.speeds_rpm)
        _increasing("throttles", self.throttles)
        if self.speeds_rpm[0] != 0:
            raise InputError("must start at 0 rpm", field="speeds_rpm", value=self.speeds_rpm,
                             has_value=True)
        if self.throttles[0] != 0 or self.throttles[-1] != 1:
            raise InputError("must run from 0 to 1", field="throttles", value=self.throttles,
                             has_value=True)
        if len(self.torque) != len(self.throttles) or any(
                len(row) != len(self.speeds_rpm) for row in self.torque):
            raise InputError(f"must have {len(self.throttles)} rows of {len(self.speeds_rpm)} "
                             "values (throttles × speeds)", field="torque")
        for row in self.torque:
            for value in row:
                _finite("torque", value)
            if row[0] != 0:
                raise InputError("must be 0 at 0 rpm", field="torque", value=row[0], has_value=True)

    def torque_at(self, throttle: float, speed: float) -> float:
        """Torque [N·m] at ``throttle`` [0..1] and engine ``speed`` [rad/s]."""
        throttles, speeds_rpm, table = self.tables()
        return float(_map_torque(throttles, speeds_rpm, table, throttle, speed))

    def tables(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(throttles, speeds [rev/min], torque [N·m] by throttle and speed) as float64
        arrays, as the compiled step reads them."""
        return (np.array(self.throttles, dtype=np.float64),
                np.array(self.speeds_rpm, dtype=np.float64),
                np.array(self.torque, dtype=np.float64))

    @property
    def max_speed(self) -> float:
        """Last tabulated engine speed [rad/s]."""
        return self.speeds_rpm[-1] * RPM


# A small two-stroke's map, constructed (not measured): the full-throttle row peaks
# at 12.75 N·m (1.3 kgf·m) at 8000 rpm, the Yamaha RD125's published figure; the
# shape around it, the closed-throttle drag −(0.6 + 0.2·n/1000 rpm) N·m, the part-
# throttle rows (fraction 1 − (1 − θ)^p of the span, p from 5 at 0 rpm to 1 at
# 11000 rpm) and the fuel cut above 10000 rpm are our assumptions.
RD125_ENGINE = EngineMap(
    speeds_rpm=(0.0, 1000.0, 2000.0, 3000.0, 4000.0, 5000.0, 6000.0, 7000.0, 8000.0, 9000.0,
                10000.0, 10500.0, 11000.0),
    throttles=(0.0, 0.05, 0.1, 0.2, 0.35, 0.5, 0.75, 1.0),
    torque=(
        (0.0, -0.8, -1.0, -1.2, -1.4, -1.6, -1.8, -2.0, -2.2, -2.4, -2.6, -2.7, -2.8),
        (0.0, 0.32, 0.38, 0.34, 0.25, 0.1, -0.1, -0.36, -0.68, -1.16, -1.75, -2.7, -2.8),
        (0.0, 1.25, 1.54, 1.67, 1.69, 1.62, 1.44, 1.17, 0.76, 0.03, -0.91, -2.7, -2.8),
        (0.0, 2.62, 3.3, 3.75, 4.01, 4.14, 4.08, 3.86, 3.37, 2.27, 0.71, -2.7, -2.8),
        (0.0, 3.78, 4.89, 5.72, 6.35, 6.83, 7.06, 7.07, 6.68, 5.26, 3.0, -2.7, -2.8),
        (0.0, 4.29, 5.64, 6.73, 7.65, 8.45, 9.01, 9.36, 9.24, 7.79, 5.1, -2.7, -2.8),
        (0.0, 4.49, 5.98, 7.26, 8.43, 9.56, 10.55, 11.44, 11.93, 10.87, 8.1, -2.7, -2.8),
        (0.0, 4.5, 6.0, 7.3, 8.5, 9.7, 10.8, 11.9, 12.75, 12.2, 10.0, -2.7, -2.8),
    ),
)


@dataclass(frozen=True, slots=True)
class MotorcycleLongitudinalParams:
    """Parameters of the longitudinal model (Arioui et al. 2010, eq. 36), SI units."""

    bike_mass: float  # motorcycle, ready to ride [kg]
    rider_mass: float  # [kg]
    wheelbase: float  # [m]
    cg_ahead_of_rear_axle: float  # centre of mass of motorcycle and rider [m]
    front_wheel_radius: float  # R_f [m]
    rear_wheel_radius: float  # R_r [m]
    front_wheel_inertia: float  # I_wf, spin [kg·m²]
    rear_wheel_inertia: float  # I_wr, spin, with the gearbox output side [kg·m²]
    engine_inertia: float  # crank, flywheel and clutch drum, at engine speed [kg·m²]
    engine_map: EngineMap
    idle_speed: float  # engine speed the idle governor holds [rad/s]
    idle_throttle: float  # throttle the governor adds when the engine is 500 rpm slow [-]
    gear_ratios: tuple[float, ...]  # engine rev per gearbox output rev, gears 1..n [-]
    final_drive_ratio: float  # gearbox output rev per rear wheel rev [-]
    drivetrain_efficiency: float  # η, engine to rear wheel [-]
    clutch_capacity: float  # torque the fully engaged clutch transmits [N·m]
    front_brake_torque: float  # front brake torque at full lever [N·m]
    rear_brake_torque: float  # rear brake torque at full pedal [N·m]
    rolling_coefficient: float  # C_rr, M_r = C_rr·N·R [-]
    air_density: float  # ρ [kg/m³]
    drag_area: float  # Cd·A [m²]
    slip_stiffness: float  # longitudinal slip stiffness per unit load, C_κ [1/unit slip]
    friction_coefficient: float  # μ, peak tyre–road friction [-]
    slip_speed_floor: float = 1.0  # v_floor in the slip's denominator [m/s]
    grade: float = 0.0  # θ, positive uphill [rad]
    gravity: float = STANDARD_GRAVITY  # [m/s²]

    def __post_init__(self) -> None:
        for f in fields(self):
            if f.name not in ("engine_map", "gear_ratios"):
                _finite(f.name, getattr(self, f.name))
        if not isinstance(self.engine_map, EngineMap):
            raise InputError("must be an EngineMap", field="engine_map", value=self.engine_map,
                             has_value=True)
        require_positive(self, ("bike_mass", "wheelbase", "front_wheel_radius",
                                "rear_wheel_radius", "front_wheel_inertia", "rear_wheel_inertia",
                                "engine_inertia", "idle_speed", "final_drive_ratio",
                                "slip_stiffness", "friction_coefficient", "slip_speed_floor",
                                "gravity"))
        require_non_negative(self, ("rider_mass", "idle_throttle", "clutch_capacity",
                                    "front_brake_torque", "rear_brake_torque",
                                    "rolling_coefficient", "air_density", "drag_area"))
        if not 0 < self.cg_ahead_of_rear_axle < self.wheelbase:
            raise InputError("must lie between the axles: > 0 and < wheelbase (m)",
                             field="cg_ahead_of_rear_axle", value=self.cg_ahead_of_rear_axle,
                             has_value=True)
        if not 0 < self.drivetrain_efficiency <= 1:
            raise InputError("must be in (0, 1]", field="drivetrain_efficiency",
                             value=self.drivetrain_efficiency, has_value=True)
        if not self.idle_throttle <= 1:
            raise InputError("must be <= 1", field="idle_throttle", value=self.idle_throttle,
                             has_value=True)
        if not -math.pi / 4 < self.grade < math.pi / 4:
            raise InputError("must be within ±45° (in radians)", field="grade", value=self.grade,
                             has_value=True)
        if not isinstance(self.gear_ratios, tuple) or not self.gear_ratios:
            raise InputError("must be a non-empty tuple of ratios", field="gear_ratios",
                             value=self.gear_ratios, has_value=True)
        for ratio in self.gear_ratios:
            if not _finite("gear_ratios", ratio) > 0:
                raise InputError("must all be > 0", field="gear_ratios", value=self.gear_ratios,
                                 has_value=True)

    @classmethod
    def yamaha_rd125(cls) -> MotorcycleLongitudinalParams:
        """Yamaha RD125 (1974–75) with a 75 kg rider.

        From its published specification (motorcyclespecs.co.za, "Yamaha RD 125
        1974-75"): wet weight 115 kg, wheelbase 1.245 m, overall gear ratios
        34.52, 19.67, 14.11, 11.34, 9.11 (engine to rear wheel; the page does not
        split them, so the final drive ratio is 1 here), peak torque 1.3 kgf·m at
        8000 rpm (:data:`RD125_ENGINE`), tyres 2.75-18 front and 3.00-18 rear
        (radii from rim plus section height). The page's 12.4 kW at 8500 rpm is
        more than that torque curve gives (about 11 kW); we keep the torque.
        Everything else is assumed, not sourced: the rider, the centre of mass
        (45 % of the wheelbase ahead of the rear axle), the inertias, the clutch
        (1.5 × peak torque), the brakes (enough to lock either wheel), C_rr,
        CdA, and the tyre (C_κ = 15, μ = 1, dry road).
        """
        return cls(
            bike_mass=115.0, rider_mass=75.0, wheelbase=1.245, cg_ahead_of_rear_axle=0.56,
            front_wheel_radius=0.2286 + 2.75 * 0.0254, rear_wheel_radius=0.2286 + 3.00 * 0.0254,
            front_wheel_inertia=0.35, rear_wheel_inertia=0.45, engine_inertia=0.01,
            engine_map=RD125_ENGINE, idle_speed=1500.0 * RPM, idle_throttle=0.1,
            gear_ratios=(34.52, 19.67, 14.11, 11.34, 9.11), final_drive_ratio=1.0,
            drivetrain_efficiency=0.92, clutch_capacity=19.0,
            front_brake_torque=350.0, rear_brake_torque=350.0,
            rolling_coefficient=0.015, air_density=1.2, drag_area=0.45,
            slip_stiffness=15.0, friction_coefficient=1.0,
        )

    @property
    def mass(self) -> float:
        """Motorcycle plus rider [kg]."""
        return self.bike_mass + self.rider_mass

    @property
    def gears(self) -> int:
        """Number of forward gears."""
        return len(self.gear_ratios)

    def with_overrides(self, **overrides: Any) -> MotorcycleLongitudinalParams:
        """A copy with some parameters changed (validated again)."""
        return with_overrides(self, overrides)


PRESETS: dict[str, MotorcycleLongitudinalParams] = {
    "YamahaRD125": MotorcycleLongitudinalParams.yamaha_rd125(),
}


@dataclass(frozen=True, slots=True)
class RiderControls:
    """The rider's controls: throttle, front brake lever, rear brake pedal and clutch
    engagement, each [0..1] (clutch 1: lever released, engaged), and the gear (0: neutral).
    """

    throttle: float = 0.0
    front_brake: float = 0.0
    rear_brake: float = 0.0
    clutch: float = 1.0
    gear: int = 0

    def __post_init__(self) -> None:
        for name in ("throttle", "front_brake", "rear_brake", "clutch"):
            value = _finite(name, getattr(self, name))
            if not 0.0 <= value <= 1.0:
                raise InputError("must be within [0, 1]", field=name, value=value, has_value=True)
        if isinstance(self.gear, bool) or not isinstance(self.gear, int) or self.gear < 0:
            raise InputError("must be an integer >= 0 (0: neutral)", field="gear", value=self.gear,
                             has_value=True)


class LongitudinalState(NamedTuple):
    """Longitudinal state: distance [m], speed [m/s], wheel and engine speeds [rad/s],
    the gear engaged and whether the clutch is locked. (A named tuple: the motorcycle makes
    one at every 1 kHz step, and a tuple is made several times faster than a frozen
    dataclass.)"""

    position: float = 0.0
    speed: float = 0.0
    front_wheel_speed: float = 0.0
    rear_wheel_speed: float = 0.0
    engine_speed: float = 0.0
    gear: int = 0
    clutch_locked: bool = False


class _Constants(NamedTuple):
    """The float64 vector of the compiled step: parameters and what follows from them."""

    mass: int = SCALAR  # motorcycle plus rider [kg]
    front_load: int = SCALAR  # static normal loads [N]
    rear_load: int = SCALAR
    grade_force: int = SCALAR  # m·g·sin θ [N]
    drag: int = SCALAR  # ½ρ·CdA [kg/m]
    roll_front: int = SCALAR  # C_rr·N·R [N·m]
    roll_rear: int = SCALAR
    front_radius: int = SCALAR  # [m]
    rear_radius: int = SCALAR
    front_inertia: int = SCALAR  # [kg·m²]
    rear_inertia: int = SCALAR
    engine_inertia: int = SCALAR
    idle_speed: int = SCALAR  # [rad/s]
    idle_throttle: int = SCALAR  # [-]
    efficiency: int = SCALAR  # η [-]
    clutch_capacity: int = SCALAR  # [N·m]
    front_brake_torque: int = SCALAR  # [N·m]
    rear_brake_torque: int = SCALAR
    slip_stiffness: int = SCALAR  # C_κ [1/unit slip]
    friction: int = SCALAR  # μ [-]
    slip_floor: int = SCALAR  # v_floor [m/s]


CONSTANTS = offsets(_Constants)


class MotorcycleLongitudinalModel:
    """Eq. 36 with its constants worked out once. Pure: :meth:`step` maps
    (state, controls, dt) to the next state and keeps nothing between calls.

    The step is a compiled kernel (:mod:`bikesim.foundation.jit`) of the parameters packed
    as float64 arrays; it runs at the master's 1 kHz."""

    __slots__ = ("_ratios", "constants", "engine_tables", "params")

    def __init__(self, params: MotorcycleLongitudinalParams) -> None:
        self.params = params
        p = params
        weight = p.mass * p.gravity
        front_load = weight * math.cos(p.grade) * p.cg_ahead_of_rear_axle / p.wheelbase
        rear_load = weight * math.cos(p.grade) - front_load
        self.constants = pack(
            CONSTANTS, mass=p.mass, front_load=front_load, rear_load=rear_load,
            grade_force=weight * math.sin(p.grade), drag=0.5 * p.air_density * p.drag_area,
            roll_front=p.rolling_coefficient * front_load * p.front_wheel_radius,
            roll_rear=p.rolling_coefficient * rear_load * p.rear_wheel_radius,
            front_radius=p.front_wheel_radius, rear_radius=p.rear_wheel_radius,
            front_inertia=p.front_wheel_inertia, rear_inertia=p.rear_wheel_inertia,
            engine_inertia=p.engine_inertia, idle_speed=p.idle_speed,
            idle_throttle=p.idle_throttle, efficiency=p.drivetrain_efficiency,
            clutch_capacity=p.clutch_capacity, front_brake_torque=p.front_brake_torque,
            rear_brake_torque=p.rear_brake_torque, slip_stiffness=p.slip_stiffness,
            friction=p.friction_coefficient, slip_floor=p.slip_speed_floor)
        """The packed :data:`CONSTANTS` (float64)."""
        self.engine_tables = p.engine_map.tables()
        """The engine map as the compiled step reads it (:meth:`EngineMap.tables`)."""
        # Engine revolutions per rear wheel revolution, by gear (0: neutral).
        self._ratios = tuple(0.0 if gear == 0 else p.gear_ratios[gear - 1] * p.final_drive_ratio
                             for gear in range(p.gears + 1))

    def overall_ratio(self, gear: int) -> float:
        """Engine revolutions per rear wheel revolution in ``gear`` (0 in neutral)."""
        p = self.params
        if not 0 <= gear <= p.gears:
            raise InputError(f"must be 0 (neutral) to {p.gears}", field="gear", value=gear,
                             has_value=True)
        return self._ratios[gear]

    def gearbox_input_speed(self, state: LongitudinalState) -> float:
        """Speed of the clutch's gearbox side [rad/s], at engine speed scale."""
        return self.overall_ratio(state.gear) * state.rear_wheel_speed

    def rolling(self, speed: float, gear: int = 0, engine_speed: float | None = None,
                position: float = 0.0) -> LongitudinalState:
        """A state rolling freely at ``speed`` [m/s]: wheels matched, clutch locked in
        ``gear`` (engine at the matching speed) or, in neutral, the engine at
        ``engine_speed`` (default idle)."""
        p = self.params
        wf, wr = speed / p.front_wheel_radius, speed / p.rear_wheel_radius
        ratio = self.overall_ratio(gear)
        if gear:
            return LongitudinalState(position, speed, wf, wr, ratio * wr, gear, True)
        engine = p.idle_speed if engine_speed is None else engine_speed
        return LongitudinalState(position, speed, wf, wr, engine, 0, False)

    def engine_torque(self, throttle: float, speed: float) -> float:
        """Engine torque [N·m] at the rider's ``throttle`` and engine ``speed`` [rad/s],
        idle governor included."""
        return float(_engine_torque(self.constants, *self.engine_tables, throttle, speed))

    def tyre_force(self, speed: float, wheel_speed: float, radius: float,
                   load: float) -> tuple[float, float, float]:
        """Tractive force [N] and its derivatives by wheel speed [N·s/rad] and vehicle
        speed [N·s/m] (the slip's denominator held)."""
        force, d_omega, d_v = _tyre_force(self.constants, speed, wheel_speed, radius, load)
        return float(force), float(d_omega), float(d_v)

    def step(self, state: LongitudinalState, controls: RiderControls, dt: float) -> LongitudinalState:
        """Advance by ``dt`` [s] with the controls held."""
        if not (math.isfinite(dt) and dt > 0):
            raise InputError("must be > 0 (s)", field="dt", value=dt, has_value=True)
        gear = controls.gear
        position, speed, front, rear, engine, locked = longitudinal_step(
            self.constants, *self.engine_tables, state.position, state.speed,
            state.front_wheel_speed, state.rear_wheel_speed, state.engine_speed, state.gear,
            state.clutch_locked, self.overall_ratio(gear), controls.throttle,
            controls.front_brake, controls.rear_brake, controls.clutch, gear, dt)
        return LongitudinalState(position, speed, front, rear, engine, gear, locked)


# The kernels below are the model's arithmetic. They keep Python's own operations in
# Python's order, with Python's max and min (larger, smaller): a compiled trial is bit for
# bit the trial the same equations give in Python.


@kernel
def _bracket(grid: np.ndarray, value: float) -> tuple[int, float]:
    """Index of the cell holding ``value`` and the fraction across it (clamped)."""
    last = len(grid) - 1
    if value <= grid[0]:
        return 0, 0.0
    if value >= grid[last]:
        return last - 1, 1.0
    lo, hi = 0, last
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if grid[mid] <= value:
            lo = mid
        else:
            hi = mid
    return lo, (value - grid[lo]) / (grid[lo + 1] - grid[lo])


@kernel
def _map_torque(throttles: np.ndarray, speeds_rpm: np.ndarray, table: np.ndarray,
                throttle: float, speed: float) -> float:
    """:meth:`EngineMap.torque_at` on the map's :meth:`EngineMap.tables`."""
    rpm = speed / RPM
    i, ti = _bracket(throttles, throttle)
    j, tj = _bracket(speeds_rpm, rpm)
    at_low = table[i, j] + tj * (table[i, j + 1] - table[i, j])
    at_high = table[i + 1, j] + tj * (table[i + 1, j + 1] - table[i + 1, j])
    return at_low + ti * (at_high - at_low)  # type: ignore[no-any-return]


@kernel
def _engine_torque(c: np.ndarray, throttles: np.ndarray, speeds_rpm: np.ndarray,
                   table: np.ndarray, throttle: float, speed: float) -> float:
    slow = (c[CONSTANTS.idle_speed] - speed) / (500.0 * RPM)
    governor = c[CONSTANTS.idle_throttle] * smaller(larger(slow, 0.0), 1.0)
    return _map_torque(throttles, speeds_rpm, table, larger(throttle, governor), speed)


@kernel
def _tyre_force(c: np.ndarray, speed: float, wheel_speed: float, radius: float,
                load: float) -> tuple[float, float, float]:
    slip_velocity = wheel_speed * radius - speed
    denominator = larger(larger(speed, wheel_speed * radius), c[CONSTANTS.slip_floor])
    stiffness = c[CONSTANTS.slip_stiffness] * load / denominator  # N per m/s of slip velocity
    force = stiffness * slip_velocity
    limit = c[CONSTANTS.friction] * load
    if force > limit:
        return limit, 0.0, 0.0
    if force < -limit:
        return -limit, 0.0, 0.0
    return force, stiffness * radius, -stiffness


@kernel
def _wheel_torque(c: np.ndarray, clutch_torque: float, ratio: float) -> float:
    # Power flows through the drivetrain with loss η either way.
    eta = c[CONSTANTS.efficiency]
    torque = ratio * clutch_torque
    return torque * eta if torque >= 0.0 else torque / eta  # type: ignore[no-any-return]


@kernel
def _locked_clutch_torque(c: np.ndarray, speed: float, rear_wheel_speed: float, ratio: float,
                          engine: float, brake: float) -> float:
    """Torque the clutch must carry to keep the drivetrain locked [N·m]."""
    radius = c[CONSTANTS.rear_radius]
    force, _, _ = _tyre_force(c, speed, rear_wheel_speed, radius, c[CONSTANTS.rear_load])
    friction = brake + c[CONSTANTS.roll_rear] if rear_wheel_speed > 0.0 else 0.0
    engine_inertia = c[CONSTANTS.engine_inertia]
    inertia = c[CONSTANTS.rear_inertia] + ratio * ratio * engine_inertia
    wheel_accel = (_wheel_torque(c, engine, ratio) - radius * force - friction) / inertia
    return engine - engine_inertia * ratio * wheel_accel  # type: ignore[no-any-return]


@kernel
def longitudinal_step(c: np.ndarray, throttles: np.ndarray, speeds_rpm: np.ndarray, table: np.ndarray,
          position: float, speed: float, front: float, rear: float, engine_speed: float,
          state_gear: int, state_locked: bool, ratio: float, throttle: float,
          front_brake_lever: float, rear_brake_lever: float, clutch: float, gear: int,
          dt: float) -> tuple[float, float, float, float, float, bool]:
    """One step of :meth:`MotorcycleLongitudinalModel.step`: the state after ``dt`` [s] as
    (position, speed, front and rear wheel spins, engine speed, clutch locked)."""
    capacity = clutch * c[CONSTANTS.clutch_capacity] if gear else 0.0
    front_brake = front_brake_lever * c[CONSTANTS.front_brake_torque]
    rear_brake = rear_brake_lever * c[CONSTANTS.rear_brake_torque]
    engine = _engine_torque(c, throttles, speeds_rpm, table, throttle, engine_speed)
    locked = state_locked and gear == state_gear and gear != 0
    clutch_torque = 0.0
    if locked:
        needed = _locked_clutch_torque(c, speed, rear, ratio, engine, rear_brake)
        if abs(needed) > capacity:
            locked = False
            clutch_torque = math.copysign(capacity, needed)
    elif capacity > 0.0:
        slip = engine_speed - ratio * rear
        if slip != 0.0:
            clutch_torque = math.copysign(capacity, slip)
        else:
            needed = _locked_clutch_torque(c, speed, rear, ratio, engine, rear_brake)
            clutch_torque = math.copysign(smaller(capacity, abs(needed)), needed)
    engine_inertia = c[CONSTANTS.engine_inertia]
    if locked:
        rear_inertia = c[CONSTANTS.rear_inertia] + ratio * ratio * engine_inertia
        drive = _wheel_torque(c, engine, ratio)
    else:
        rear_inertia = c[CONSTANTS.rear_inertia]
        drive = _wheel_torque(c, clutch_torque, ratio)
    new_speed, new_front, new_rear = _advance_chassis(c, speed, front, rear, drive, rear_inertia,
                                                      front_brake, rear_brake, dt)
    new_position = position + 0.5 * dt * (speed + new_speed)
    if locked:
        return new_position, new_speed, new_front, new_rear, ratio * new_rear, True
    # Engine against the clutch torque, by Heun's method.
    k1 = (engine - clutch_torque) / engine_inertia
    predicted = larger(engine_speed + dt * k1, 0.0)
    k2 = (_engine_torque(c, throttles, speeds_rpm, table, throttle, predicted)
          - clutch_torque) / engine_inertia
    new_engine = larger(engine_speed + 0.5 * dt * (k1 + k2), 0.0)
    if capacity > 0.0:
        before = engine_speed - ratio * rear
        after = new_engine - ratio * new_rear
        if before * after <= 0.0:
            # The slip vanished in this step: lock at the speed that conserves the
            # drivetrain's angular momentum, if the clutch can hold it.
            inertia = c[CONSTANTS.rear_inertia] + ratio * ratio * engine_inertia
            common = (c[CONSTANTS.rear_inertia] * new_rear
                      + ratio * engine_inertia * new_engine) / inertia
            common = larger(common, 0.0)
            engine_then = _engine_torque(c, throttles, speeds_rpm, table, throttle,
                                         ratio * common)
            if abs(_locked_clutch_torque(c, new_speed, common, ratio, engine_then,
                                         rear_brake)) <= capacity:
                return new_position, new_speed, new_front, common, ratio * common, True
    return new_position, new_speed, new_front, new_rear, new_engine, False


@kernel
def _wheel_part(c: np.ndarray, v: float, omega: float, radius: float, load: float,
                inertia: float, torque: float, friction: float, h: float, mass: float
                ) -> tuple[float, float, bool, float, float, float, float, float]:
    """One wheel's share of the chassis step of ``h`` [s]: its tyre force and d/dv of it,
    whether it is held (by its brake or rolling resistance), its spin's rate f_w with d/dω
    (a_ww) and d/dv (a_wv), and its terms of the speed step's numerator and denominator."""
    force, d_omega, d_v = _tyre_force(c, v, omega, radius, load)
    other = torque - radius * force
    if omega <= 0.0 and other <= friction:
        return force, d_v, True, 0.0, 0.0, 0.0, 0.0, 0.0
    f_w = (other - friction) / inertia
    a_ww = -radius * d_omega / inertia
    a_wv = -radius * d_v / inertia
    b = d_omega / mass
    return (force, d_v, False, f_w, a_ww, a_wv, h * h * b * f_w / (1.0 - h * a_ww),
            h * h * b * a_wv / (1.0 - h * a_ww))


@kernel
def _advance_chassis(c: np.ndarray, v: float, front: float, rear: float, drive: float,
                     rear_inertia: float, front_brake: float, rear_brake: float,
                     dt: float) -> tuple[float, float, float]:
    """Vehicle speed and wheel spins after ``dt``: linearly implicit Euler."""
    h = dt
    mass = c[CONSTANTS.mass]
    # The vehicle: forces and d/dv of them.
    f_v = -c[CONSTANTS.drag] * v * v - c[CONSTANTS.grade_force]
    a_vv = -2.0 * c[CONSTANTS.drag] * v
    numerator = 0.0
    denominator = 1.0
    force, d_v, held, f_wf, a_wwf, a_wvf, to_numerator, to_denominator = _wheel_part(
        c, v, front, c[CONSTANTS.front_radius], c[CONSTANTS.front_load],
        c[CONSTANTS.front_inertia], 0.0, front_brake + c[CONSTANTS.roll_front], h, mass)
    f_v += force
    a_vv += d_v
    if not held:
        numerator += to_numerator
        denominator -= to_denominator
    force, d_v, held, f_wr, a_wwr, a_wvr, to_numerator, to_denominator = _wheel_part(
        c, v, rear, c[CONSTANTS.rear_radius], c[CONSTANTS.rear_load], rear_inertia, drive,
        rear_brake + c[CONSTANTS.roll_rear], h, mass)
    f_v += force
    a_vv += d_v
    if not held:
        numerator += to_numerator
        denominator -= to_denominator
    f_v /= mass
    a_vv /= mass
    dv = (h * f_v + numerator) / (denominator - h * a_vv)
    new_speed = larger(v + dv, 0.0)
    new_front = larger(front + (h * f_wf + h * a_wvf * dv) / (1.0 - h * a_wwf), 0.0)
    new_rear = larger(rear + (h * f_wr + h * a_wvr * dv) / (1.0 - h * a_wwr), 0.0)
    if new_front == 0.0 and new_rear == 0.0 and new_speed < _REST_SPEED:
        # Below the slip floor a skidding tyre's force fades with the speed, which
        # would then only decay; with both wheels held, static friction stops it.
        new_speed = 0.0
    return new_speed, new_front, new_rear
