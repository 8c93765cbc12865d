"""Path following on the Whipple bicycle: the steady-turn feedforward is the model's
steady turn, and the closed loop keeps to a straight line, a lane change and a gentle
curve from 2 to 7 m/s, below and above the weave speed (Meijaard et al. 2007)."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pytest

from bikesim.errors import InputError
from bikesim.riders.path_following import (
    ArcAfterStraight,
    PathFollower,
    PathFollowingDesign,
    SteerCommand,
    StraightPath,
    design_path_follower,
    steady_turn,
)
from bikesim.riders.steering import design_schedule
from bikesim.vehicles.lateral import LateralState, WhippleLateral
from bikesim.vehicles.motorcycle_lateral import CosineLaneChange, Path
from bikesim.vehicles.whipple import PRESETS, critical_speeds

DT = 0.001  # s, dynamics step
PERIOD = 0.01  # s, the rider's control period (zero-order hold)
TICKS_PER_PERIOD = round(PERIOD / DT)
PRESET_NAMES = ("Meijaard2007Scaled24in", "Meijaard2007")
LANE_CHANGE_START = 5.0  # m of straight before the shift
LANE_CHANGE_LENGTH = 15.0  # m of travel over which the rider shifts 1.5 m
CURVE_RADIUS = 25.0  # m
CURVE_APPROACH = 10.0  # m of straight before the curve


@pytest.fixture(scope="module")
def designs() -> dict[str, PathFollowingDesign]:
    return {name: design_path_follower(PRESETS[name], PERIOD) for name in PRESET_NAMES}


@dataclass(frozen=True)
class Run:
    peak_error: float  # m, largest |lateral error| from the path at the control instants
    peak_lean: float  # rad
    peak_torque: float  # N·m
    state: LateralState  # at the end
    last: SteerCommand  # the last control period's command


def ride(design: PathFollowingDesign, preset: str, path: Path, speed: Callable[[float], float],
         duration: float, lean0: float = 0.0) -> Run:
    """Closed loop: the rider every 10 ms (held), the Whipple model by RK4 at 1 ms, and the
    rear contact moved along its heading as WhippleBicycle.step moves it (ground frame of
    the path: y and heading positive to the right)."""
    model = WhippleLateral(PRESETS[preset])
    rider = PathFollower(design, path)
    state: LateralState = (lean0, 0.0, 0.0, 0.0)
    x = y = heading = 0.0
    torque = peak_error = peak_lean = peak_torque = 0.0
    command: SteerCommand | None = None
    for k in range(round(duration / DT)):
        v = speed(k * DT)
        if k % TICKS_PER_PERIOD == 0:
            command = rider.command(state, (x, y, heading), v)
            torque = command.torque
            peak_error = max(peak_error, abs(command.offset))
            peak_torque = max(peak_torque, abs(torque))
        new = model.step_torque(state, v, 0.0, torque, DT)
        distance = v * DT
        change = model.heading_change(distance, state[1], new[1])
        mid = heading + 0.5 * change
        x += distance * math.cos(mid)
        y += distance * math.sin(mid)
        heading += change
        state = new
        peak_lean = max(peak_lean, abs(state[0]))
    assert command is not None
    return Run(peak_error, peak_lean, peak_torque, state, command)


def constant(v: float) -> Callable[[float], float]:
    return lambda t: v


# --- the feedforward and the design --------------------------------------------------------


@pytest.mark.parametrize("preset", PRESET_NAMES)
@pytest.mark.parametrize(("speed", "curvature"), [(3.0, 1 / 25), (5.0, -1 / 25), (7.0, 1 / 60)])
def test_the_steady_turn_is_an_equilibrium_of_the_whipple_model(preset: str, speed: float,
                                                                 curvature: float) -> None:
    params = PRESETS[preset]
    model = WhippleLateral(params)
    turn = steady_turn(params, speed, curvature)
    # Held at T_ss, lean and steer do not move (the simulator's own equations) ...
    accelerations = model.accelerations((turn.lean, turn.steer, 0.0, 0.0), speed, 0.0, turn.torque)
    assert accelerations == pytest.approx((0.0, 0.0), abs=1e-12)
    # ... and the rear frame yaws at v·κ: the rear contact runs on the curve.
    assert model.heading_rate(speed, turn.steer, 0.0) == pytest.approx(speed * curvature, rel=1e-12)
    # A right turn leans right; lean grows with speed.
    assert math.copysign(1.0, turn.lean) == math.copysign(1.0, curvature)
    assert abs(steady_turn(params, speed + 1.0, curvature).lean) > abs(turn.lean)


def test_the_feedback_is_the_balance_schedule_and_the_preview_decays(
        designs: dict[str, PathFollowingDesign]) -> None:
    for name, design in designs.items():
        assert design.schedule.gains == design_schedule(PRESETS[name], PERIOD).gains
        for row in design.preview_gains:
            peak = max(abs(k) for k in row)
            # Weights beyond the 2 s horizon would be below 1 % of the largest: negligible.
            assert peak > 0 and abs(row[-1]) < 0.01 * peak
    # Derived per bicycle: a different bicycle previews differently.
    a, b = (designs[name] for name in PRESET_NAMES)
    assert a.preview_gains[12] != pytest.approx(b.preview_gains[12], rel=0.05)


def test_on_a_straight_path_it_is_the_balance_rider(designs: dict[str, PathFollowingDesign]) -> None:
    """No curvature anywhere: no feedforward, no preview, and the torque of
    SteeringSchedule.steer_torque for the same state, so swapping riders changes nothing."""
    design = designs["Meijaard2007"]
    rider = PathFollower(design, StraightPath())
    for state, yaw, offset, speed in (((0.03, -0.01, 0.2, -0.4), 0.02, -0.15, 2.5),
                                      ((-0.05, 0.02, -0.1, 0.3), -0.01, 0.3, 6.1)):
        command = rider.command(state, (7.0, offset, yaw), speed)
        assert command.feedforward == 0.0 and command.preview == 0.0
        assert command.torque == pytest.approx(design.schedule.steer_torque((*state, yaw, offset), speed),
                                               rel=1e-12)


# --- the closed loop ---------------------------------------------------------------------


def test_the_low_speeds_are_below_the_weave_speed() -> None:
    # The 2 and 3 m/s cases below need the rider to stabilise an unstable bicycle.
    for name in PRESET_NAMES:
        weave, _ = critical_speeds(PRESETS[name])
        assert 3.0 < weave < 5.0


@pytest.mark.parametrize("preset", PRESET_NAMES)
@pytest.mark.parametrize("speed", [2.0, 3.0, 5.0, 7.0])
def test_on_a_straight_line_the_rider_recovers_from_a_5_degree_lean(
        designs: dict[str, PathFollowingDesign], preset: str, speed: float) -> None:
    run = ride(designs[preset], preset, StraightPath(), constant(speed), 6.0,
               lean0=math.radians(5.0))
    assert run.peak_lean < math.radians(30.0)
    assert abs(run.last.offset) < 0.05
    assert abs(run.state[0]) < math.radians(0.1) and abs(run.state[1]) < math.radians(0.1)


@pytest.mark.parametrize(("preset", "width"), [("Meijaard2007Scaled24in", 1.5), ("Meijaard2007", -1.5)])
@pytest.mark.parametrize("speed", [3.0, 5.0, 7.0])
def test_a_lane_change_of_1_5_m_over_15_m(designs: dict[str, PathFollowingDesign], preset: str,
                                          width: float, speed: float) -> None:
    design = designs[preset]
    path = CosineLaneChange(width, LANE_CHANGE_LENGTH, LANE_CHANGE_START)
    run = ride(design, preset, path, constant(speed), 35.0 / speed + 2.0)
    assert run.peak_error < 0.2
    assert run.peak_lean < math.radians(30.0)
    assert run.peak_torque < design.schedule.torque_limit  # never saturated
    assert abs(run.last.offset) < 0.01  # and settled in the new lane


@pytest.mark.parametrize(("preset", "direction"), [("Meijaard2007Scaled24in", "right"),
                                                   ("Meijaard2007", "left")])
@pytest.mark.parametrize("speed", [3.0, 5.0])
def test_a_gentle_curve_entered_from_a_straight(designs: dict[str, PathFollowingDesign], preset: str,
                                                direction: str, speed: float) -> None:
    path = ArcAfterStraight(CURVE_RADIUS, CURVE_APPROACH, "right" if direction == "right" else "left")
    run = ride(designs[preset], preset, path, constant(speed), (CURVE_APPROACH + 50.0) / speed)
    sign = 1.0 if direction == "right" else -1.0
    model_lean = steady_turn(PRESETS[preset], speed, sign / CURVE_RADIUS).lean
    assert run.state[0] == pytest.approx(model_lean, abs=math.radians(0.1))
    # Sanity: the point-mass balance of a steady turn, tan φ = v²/(g·R).
    assert run.state[0] == pytest.approx(sign * math.atan(speed**2 / (9.81 * CURVE_RADIUS)),
                                         abs=math.radians(0.25))
    assert run.peak_error < 0.2
    assert run.last.s > CURVE_APPROACH + 40.0  # the steady state was measured on the curve


def test_in_a_steady_turn_the_torque_is_the_whipple_steady_turn_torque(
        designs: dict[str, PathFollowingDesign]) -> None:
    preset, speed = "Meijaard2007Scaled24in", 4.0
    path = ArcAfterStraight(CURVE_RADIUS, CURVE_APPROACH)
    run = ride(designs[preset], preset, path, constant(speed), (CURVE_APPROACH + 50.0) / speed)
    expected = steady_turn(PRESETS[preset], speed, 1 / CURVE_RADIUS)
    last = run.last
    assert last.feedforward == pytest.approx(expected.torque, rel=1e-12)
    assert abs(last.feedback) < 1e-6 and abs(last.preview) < 1e-9
    assert last.torque == pytest.approx(expected.torque, abs=1e-6)
    assert abs(expected.torque) > 1e-3  # a real torque, not zero against zero


def test_a_lane_change_while_accelerating_from_2_to_6_m_s(designs: dict[str, PathFollowingDesign]) -> None:
    preset = "Meijaard2007Scaled24in"
    design = designs[preset]
    path = CosineLaneChange(1.5, LANE_CHANGE_LENGTH, LANE_CHANGE_START)
    run = ride(design, preset, path, lambda t: min(6.0, 2.0 + 0.8 * t), 12.0)
    assert run.last.s > LANE_CHANGE_START + LANE_CHANGE_LENGTH + 10.0  # it went through
    assert run.peak_error < 0.2
    assert run.peak_lean < math.radians(30.0)
    assert run.peak_torque < design.schedule.torque_limit
    assert abs(run.last.offset) < 0.01


def test_the_preview_is_what_keeps_a_quick_lane_change_tight(
        designs: dict[str, PathFollowingDesign]) -> None:
    """Without the preview the rider only reacts to the curvature under it: a bicycle must
    countersteer before it can lean into a turn, so it falls behind the path."""
    preset, speed = "Meijaard2007Scaled24in", 7.0
    design = designs[preset]
    blind = dataclasses.replace(design, preview_gains=tuple(tuple(0.0 for _ in row)
                                                            for row in design.preview_gains))
    path = CosineLaneChange(1.5, LANE_CHANGE_LENGTH, LANE_CHANGE_START)
    seeing = ride(design, preset, path, constant(speed), 35.0 / speed)
    reacting = ride(blind, preset, path, constant(speed), 35.0 / speed)
    assert reacting.peak_error > 3.0 * seeing.peak_error


# --- paths and inputs ----------------------------------------------------------------------


@pytest.mark.parametrize("direction", ["right", "left"])
def test_the_arc_after_a_straight_maps_points_to_their_path_coordinates(direction: str) -> None:
    path = ArcAfterStraight(20.0, 5.0, "right" if direction == "right" else "left")
    sign = 1.0 if direction == "right" else -1.0
    centre = (5.0, sign * 20.0)
    for s, offset in ((2.0, 0.3), (5.0 + 20.0 * 0.4, -0.2), (5.0 + 20.0 * 2.5, 0.5),
                      (5.0 + 20.0 * 4.0, 0.1)):
        if s <= 5.0:
            point, tangent = (s, offset), 0.0
        else:
            turned = (s - 5.0) / 20.0
            radius = 20.0 - sign * offset  # an offset to the right is inside a right turn
            point = (centre[0] + radius * math.sin(turned),
                     centre[1] - sign * radius * math.cos(turned))
            tangent = sign * turned
        got = path.frenet(point[0], point[1], tangent + 0.05)
        assert got == pytest.approx((s, offset, 0.05), abs=1e-9)
    assert list(path.curvature(np.array([0.0, 4.9, 5.1]))) == [0.0, 0.0, sign / 20.0]


def test_bad_design_inputs_are_refused() -> None:
    with pytest.raises(InputError, match="period"):
        design_path_follower(PRESETS["Meijaard2007"], 0.0)
    with pytest.raises(InputError, match="radius"):
        ArcAfterStraight(-1.0)
