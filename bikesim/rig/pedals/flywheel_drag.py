"""``flywheel_drag``: the Hank simulator's flywheel, geared hub and drag servo.

Powell, Stroh & Thomas, "Hardware Design for an Electro-Mechanical Bicycle Simulator in an
Immersive Virtual Reality Environment", Int. J. Virtual Reality 18(02), 2018 (§3.2–3.3):
a steel flywheel of I = 0.152 kg·m² turns G times per rear-wheel turn through an 11-speed
Shimano Alfine hub (hub ratios 0.527–2.153, overall drivetrain 2.306–9.419). Its kinetic
energy stands for the rider's and bicycle's: ``½·I·ω² = ½·M·v²`` gives the emulated mass
``M = I·(G/r)²`` (eq. 3.4). A servo on the flywheel resists with the air drag
``½ρCdA·v²`` (eq. 3.5) that an Arduino computes from the measured speed once per 21 ms loop;
the measured speed reaches the rendering computer 20 ms later. The hub's freewheel lets
the flywheel run on when the rider stops pushing.

Here the vehicle's speed comes from the flywheel: the unit integrates the flywheel with
the rider's drive and the servo's torque and reports its speed as the rendering computer
receives it. The servo renders the vehicle model's whole resistance (drag, rolling,
slope, bearings) and the rider's brakes. The rear wheel and the rest of the drivetrain
turn with the flywheel (``drivetrain_inertia`` at the rear axle).

Ideal configuration (no loop period, no latency, exact encoder, ideal servo): the servo's
force follows the speed continuously, and the flywheel is integrated with the same RK4
step as :meth:`bikesim.vehicles.longitudinal.LongitudinalModel.advance`, so a rig whose
emulated mass equals the model's effective mass reproduces the model.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from bikesim.errors import InputError
from bikesim.foundation.jit import kernel
from bikesim.foundation.layout import SCALAR, numbered, offsets, pack, zeros
from bikesim.rig.devices.encoder import count_step, quantise
from bikesim.rig.devices.motor import MP, MS, MotorParams, motor_tick, new_motor_state
from bikesim.rig.devices.timing import RigTiming, delay_line, delayed
from bikesim.rig.fidelity import accumulate
from bikesim.rig.packing import UnitAndMotor, out_part, pack_parts, part, stats_part
from bikesim.rig.pedals.base import OUT, PedalUnit
from bikesim.rig.unit import check_unit_params, senses_exactly, with_exact_sensing
from bikesim.vehicles.longitudinal import LongitudinalModel, LongitudinalParams

FloatArray = npt.NDArray[np.float64]

ALFINE_11_RATIOS: tuple[float, ...] = (0.527, 0.681, 0.770, 0.878, 0.995, 1.134, 1.292, 1.462,
                                       1.667, 1.888, 2.153)
"""Shimano Alfine 11-speed (SG-S700) hub ratios, gears 1–11. Powell et al. give the range
0.527–2.153; the individual ratios are Shimano's as tabulated by WikiPedalia, "Shimano
Alfine Elfgang-Naben" (Übersetzung 0,527 … 2,153)."""

HANK_FIXED_RATIO = 2.306 / 0.527
"""The fixed gearing beyond the hub (sprockets and chain): Powell et al. give the overall
drivetrain as 2.306–9.419 for hub ratios 0.527–2.153, so 4.3757 (gear 11 then gives 9.421,
the paper 9.419)."""

HANK_FLYWHEEL_INERTIA = 0.152
"""kg·m², Powell et al. §3.2 (a steel cylinder 0.709 in thick, 6.339 in in radius)."""

HANK_DRIVETRAIN_INERTIA = 0.16
"""kg·m² at the rear axle: the rear wheel, sprockets, hub and rotors that turn with the
flywheel. Not published: it is the value with which Powell et al.'s Table 1 theoretical
initial accelerations follow as P/M with M = I·(G/r)² + J/r² (least squares over its nine
rows gives 0.159; their terminal velocities fix r = 0.3048 m and A = 0.5 m², the 24-inch
bicycle, with the input torque on the rear wheel)."""

HANK_MOTOR = MotorParams(resistance=1.5, inductance=6e-3, torque_constant=0.9, back_emf_constant=0.9,
                         rotor_inertia=0.0, current_limit=10.0, voltage_limit=320.0,
                         current_loop_bandwidth=1000.0, current_loop_rate=20_000.0)
"""The drag servo (a Kollmorgen AKM53K on an AKD drive in Powell et al.). The constants are
assumed values for a servo of that frame size; Powell et al. give none. Its rotor inertia is
left out, as it is from their 0.152 kg·m²."""

HANK_TIMING = RigTiming(loop_period=0.021, latency=0.020)
"""Powell et al. §4.3: the microcontroller loops every 21 ms; 20 ms to the rendering computer."""

HANK_ENCODER_COUNTS = 2048
"""Counts per flywheel revolution of the speed signal (assumed; the paper gives none)."""


@dataclass(frozen=True, slots=True)
class FlywheelDragParams:
    """The flywheel unit: flywheel_inertia [kg·m²], hub_ratios and fixed_ratio [-] (overall
    G = hub ratio · fixed ratio, flywheel turns per rear-wheel turn), gear (1-based hub
    gear), drivetrain_inertia [kg·m²] at the rear axle, the drag servo's motor, its
    encoder's counts per flywheel revolution (0: exact) and the controller's timing."""

    flywheel_inertia: float = HANK_FLYWHEEL_INERTIA
    hub_ratios: tuple[float, ...] = ALFINE_11_RATIOS
    fixed_ratio: float = HANK_FIXED_RATIO
    gear: int = 3
    drivetrain_inertia: float = HANK_DRIVETRAIN_INERTIA
    motor: MotorParams = field(default=HANK_MOTOR)
    encoder_counts: int = HANK_ENCODER_COUNTS
    timing: RigTiming = field(default=HANK_TIMING)

    def __post_init__(self) -> None:
        check_unit_params(self, positive=("flywheel_inertia", "fixed_ratio"),
                          non_negative=("drivetrain_inertia",), own=self._check_hub)

    def _check_hub(self) -> None:
        if not self.hub_ratios or not all(r > 0 for r in self.hub_ratios):
            raise InputError("must be one or more positive ratios", field="hub_ratios",
                             value=self.hub_ratios, has_value=True)
        if not 1 <= self.gear <= len(self.hub_ratios):
            raise InputError(f"must be a hub gear, 1 to {len(self.hub_ratios)}", field="gear",
                             value=self.gear, has_value=True)

    def overall_ratio(self, gear: int | None = None) -> float:
        """G [-]: flywheel turns per rear-wheel turn in ``gear`` (default: the chosen gear)."""
        return self.hub_ratios[(self.gear if gear is None else gear) - 1] * self.fixed_ratio

    def emulated_mass(self, wheel_radius: float, gear: int | None = None) -> float:
        """M = I·(G/r)² + J/r² [kg]: Powell et al.'s eq. 3.4, M = Iω²/v² = I·(G/r)² for the
        flywheel (and the servo's rotor) alone, plus ``drivetrain_inertia`` J, which is not
        in the paper (fitted to its Table 1, :data:`HANK_DRIVETRAIN_INERTIA`)."""
        g = self.overall_ratio(gear)
        return (self.flywheel_inertia + self.motor.rotor_inertia) * (g / wheel_radius) ** 2 \
            + self.drivetrain_inertia / wheel_radius**2

    @property
    def device_limits(self) -> tuple[float, float]:
        """(motor, brake) [N·m]: the drag servo's Kt·i_max at the flywheel as its motor (it
        drives and resists), no brake."""
        return self.motor.max_torque, 0.0

    def ideal(self) -> FlywheelDragParams:
        """The same unit with no loop period, no latency, an exact encoder and an ideal servo."""
        return with_exact_sensing(self, motor=self.motor.ideal_version())

    @property
    def is_ideal(self) -> bool:
        return senses_exactly(self) and self.motor.ideal


class _Params(NamedTuple):
    """The flywheel unit's own parameters (part ``unit`` of its parameter buffer)."""

    dt: int = SCALAR               # [s]
    mass: int = SCALAR             # the emulated mass [kg]
    g_over_r: int = SCALAR         # flywheel radians per metre of road [rad/m]
    drive: int = SCALAR            # crank torque to force at the road [1/m]
    drag: int = SCALAR             # ½ρCdA [kg/m]
    resistance: int = SCALAR       # the speed-independent resistance [N]
    viscous: int = SCALAR          # the bearings' [N·s/m]
    loop: int = SCALAR             # the controller's loop period [ticks]
    count_step: int = SCALAR       # one encoder count [rad] (0: exact)
    ideal: int = SCALAR            # 1: the ideal configuration


class _State(NamedTuple):
    """The flywheel unit's own state (part ``unit`` of its state buffer)."""

    speed: int = SCALAR              # road-equivalent [m/s]
    flywheel_angle: int = SCALAR     # [rad]
    last_counts: int = SCALAR        # the encoder at the controller's last loop [rad]
    measured_speed: int = SCALAR     # at the controller's last loop [m/s]
    current_reference: int = SCALAR  # [A]
    tick: int = SCALAR


class _StateParts(NamedTuple):
    unit: int
    motor: int
    delay: int


K = offsets(_Params)
X = offsets(_State)
PARAM_PARTS = numbered(UnitAndMotor)
STATE_PARTS = numbered(_StateParts)


@kernel
def _resistance(p: FloatArray, v: float) -> float:
    if v <= 0.0:
        return 0.0
    return float(p[K.drag] * v * v + p[K.resistance] + p[K.viscous] * v)


@kernel
def flywheel_tick(p: FloatArray, s: FloatArray, mp: FloatArray, ms: FloatArray, delay: FloatArray,
                  out: FloatArray, stats: FloatArray, rider_torque: float, brake_force: float) -> float:
    """One tick of the flywheel unit; returns the speed [m/s] the vehicle model receives."""
    dt, mass, g_over_r = p[K.dt], p[K.mass], p[K.g_over_r]
    drive = rider_torque * p[K.drive] if rider_torque > 0.0 else 0.0
    v = s[X.speed]
    if p[K.ideal] != 0.0:
        # The servo's force follows the speed within the step: the model's own RK4 step.
        inv = 1.0 / mass
        drag, resistance, viscous = p[K.drag] * inv, p[K.resistance] * inv, p[K.viscous] * inv
        force = (drive - brake_force) * inv - resistance
        if v <= 0.0 and force <= 0.0:
            v_new = 0.0
        else:
            if v < 0.0:
                v = 0.0
            k1 = force - drag * v * abs(v) - viscous * v
            v2 = max(0.0, v + 0.5 * dt * k1)
            k2 = force - drag * v2 * abs(v2) - viscous * v2
            v3 = max(0.0, v + 0.5 * dt * k2)
            k3 = force - drag * v3 * abs(v3) - viscous * v3
            v4 = max(0.0, v + dt * k3)
            k4 = force - drag * v4 * abs(v4) - viscous * v4
            v_new = max(0.0, v + dt * (k1 + 2.0 * k2 + 2.0 * k3 + k4) / 6.0)
        desired = (_resistance(p, v) + brake_force) / g_over_r
        rendered = desired
        current = -desired / mp[MP.torque_constant]
        reported = v_new
        saturated = 0.0
    else:
        loop = int(p[K.loop])
        tick = int(s[X.tick])
        if tick % loop == 0:
            # The microcontroller's loop: read the speed, command the drag.
            q = quantise(s[X.flywheel_angle], p[K.count_step])
            vmeas = 0.0 if tick == 0 else (q - s[X.last_counts]) / (loop * dt) / g_over_r
            s[X.last_counts] = q
            s[X.measured_speed] = vmeas
            force_cmd = _resistance(p, vmeas) + brake_force
            s[X.current_reference] = -force_cmd / g_over_r / mp[MP.torque_constant]
        s[X.tick] = tick + 1.0
        tau = motor_tick(mp, ms, s[X.current_reference], v * g_over_r, 1.0)
        servo = tau * g_over_r  # N at the road; negative resists
        v_new = v + dt * (drive + servo) / mass
        if v_new < 0.0:
            v_new = 0.0  # the freewheel and the controller never turn the flywheel backwards
        s[X.flywheel_angle] += 0.5 * dt * (v + v_new) * g_over_r
        desired = (_resistance(p, v) + brake_force) / g_over_r
        rendered = -tau
        current = ms[MS.mean_current]
        saturated = 1.0 if abs(s[X.current_reference]) > mp[MP.current_limit] else 0.0
        reported = delayed(delay, s[X.measured_speed])
    s[X.speed] = v_new
    out[OUT.drive_torque] = rider_torque
    out[OUT.speed] = v_new
    out[OUT.reported_speed] = reported
    out[OUT.desired_torque] = desired
    out[OUT.rendered_torque] = rendered
    out[OUT.device_speed] = v_new * g_over_r
    out[OUT.motor_current] = current
    out[OUT.saturated] = saturated
    accumulate(stats, desired, rendered, saturated, reported - v_new)
    return reported


@kernel
def flywheel_step(P: FloatArray, S: FloatArray, rider_torque: float, brake_force: float) -> float:
    """:func:`flywheel_tick` on packed buffers (one call per tick)."""
    return flywheel_tick(part(P, PARAM_PARTS.unit), part(S, STATE_PARTS.unit), part(P, PARAM_PARTS.motor),
                         part(S, STATE_PARTS.motor), part(S, STATE_PARTS.delay), out_part(S, STATE_PARTS),
                         stats_part(S, STATE_PARTS), rider_torque, brake_force)


class FlywheelDrag(PedalUnit):
    """The Hank flywheel unit for a vehicle model ``vehicle`` (its wheel radius, chain gear
    ratio and efficiency, and the resistance the servo renders) at ticks of ``dt`` [s]."""

    kind = "flywheel_drag"
    speed_source = True

    def __init__(self, params: FlywheelDragParams, vehicle: LongitudinalParams, dt: float) -> None:
        super().__init__(dt)
        self.params = params
        self.vehicle = vehicle
        loop, latency = params.timing.ticks(dt)
        r = vehicle.wheel_radius
        g_over_r = params.overall_ratio() / r
        p = pack(K, dt=dt, mass=params.emulated_mass(r), g_over_r=g_over_r,
                 drive=vehicle.drivetrain_efficiency / (vehicle.gear_ratio * r),
                 drag=vehicle.drag_constant,
                 resistance=LongitudinalModel.speed_independent_resistance(vehicle),
                 viscous=vehicle.bearing_viscous, loop=loop,
                 count_step=count_step(params.encoder_counts), ideal=1.0 if params.is_ideal else 0.0)
        self._P, (self._p, self._mp) = pack_parts(PARAM_PARTS, unit=p, motor=params.motor.array(dt))
        self._latency = latency
        self._loop = loop
        self.reset()

    def reset(self) -> None:
        self._s, self._ms, *_ = self._load_state(STATE_PARTS, tick=X.tick, loop=self._loop,
                                                 ring=(STATE_PARTS.delay, self._latency),
                                                 unit=zeros(X), motor=new_motor_state(),
                                                 delay=delay_line(self._latency))

    def step(self, rider_torque: float, brake_force: float = 0.0, model_speed: float = 0.0,
             model_accel: float = 0.0) -> float:
        """Returns the rider's torque unchanged (the flywheel, not the model, feels it);
        the vehicle takes its speed from ``out[OUT.reported_speed]`` (also :meth:`speed_for_model`)."""
        flywheel_step(self._P, self._S, rider_torque, brake_force)
        return rider_torque

    def speed_for_model(self) -> float:
        """The speed [m/s] the vehicle model receives after the last step."""
        return float(self.out[OUT.reported_speed])

    @property
    def speed(self) -> float:
        """The flywheel's road-equivalent speed [m/s]."""
        return float(self._s[X.speed])

    @property
    def sampled_speed(self) -> float:
        """The speed [m/s] the microcontroller measured at its last loop (the true speed in the
        ideal configuration), before the link's latency."""
        return float(self._s[X.speed] if self.params.is_ideal else self._s[X.measured_speed])

    @property
    def emulated_mass(self) -> float:
        return float(self._p[K.mass])

    @property
    def intended_mass(self) -> float:
        return self.vehicle.effective_mass


def best_gear(params: FlywheelDragParams, mass: float, wheel_radius: float) -> tuple[int, float]:
    """The hub gear whose emulated mass is nearest ``mass`` [kg], and that mass [kg]."""
    if not (math.isfinite(mass) and mass > 0):
        raise InputError("must be a positive mass in kg", field="--mass", value=mass, has_value=True)
    masses = [params.emulated_mass(wheel_radius, gear) for gear in range(1, len(params.hub_ratios) + 1)]
    index = min(range(len(masses)), key=lambda i: abs(masses[i] - mass))
    return index + 1, masses[index]
