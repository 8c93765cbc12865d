"""The pieces of a participant's real-time trial that need no clock: rider scripts, the
sensor checks of the failsafe, the virtual rig's fault settings, the operator's view."""

from __future__ import annotations

import io
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from pydantic import ValidationError

from bikesim.errors import InputError
from bikesim.hil.component import ScriptedRider, sensor_problem
from bikesim.hil.link import LinkStats
from bikesim.hil.operator import OperatorView, designed_gaps, gap_text
from bikesim.hil.pacing import Pacer
from bikesim.hil.protocol import STATUS_EMERGENCY_STOP, SensorPacket
from bikesim.hil.script import RiderScript, load_script
from bikesim.hil.virtual_rig import Faults, StuckSensor, VirtualRigStats
from bikesim.protocol.load import load_experiment
from bikesim.review.trial import open_trial
from bikesim.rig.settings import LinkSettings
from bikesim.session.trial import planned_vehicles, run_trial
from tests.hil.virtual import DEMO_REALTIME, PUSH_OFF, ROOT

HEADER = "time,pedal_torque,front_brake,rear_brake,handlebar_angle\n"


def _script(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "rider.csv"
    path.write_text(text, encoding="utf-8")
    return path


def test_a_script_interpolates_between_its_rows_and_holds_at_its_ends(tmp_path: Path) -> None:
    script = load_script(_script(tmp_path, HEADER + "# comment\n1,0,0,0,0\n3,20,0.5,0,0.2\n"))
    assert script.at(0.0).pedal_torque == 0.0
    middle = script.at(2.0)
    assert (middle.pedal_torque, middle.front_brake, middle.handlebar_angle) == pytest.approx((10, 0.25, 0.1))
    assert middle.handlebar_rate == pytest.approx(0.1)  # rad/s, the row's slope
    late = script.at(10.0)
    assert (late.pedal_torque, late.handlebar_rate) == (20.0, 0.0)


def test_the_shipped_push_off_script_is_the_synthetic_rider_of_the_virtual_rig() -> None:
    shipped, synthetic = load_script(PUSH_OFF), RiderScript.push_off(2.0, 30.0)
    for t in (0.0, 1.0, 2.0, 2.0005, 2.001, 5.0):
        assert shipped.at(t) == synthetic.at(t)


@pytest.mark.parametrize(("text", "message"), [
    ("", "the rider script is empty"),
    ("time,torque\n0,1\n", ":1: 'time,torque': the header must be"),
    (HEADER, "has a header but no rows"),
    (HEADER + "0,1,0,0\n", ":2: '0,1,0,0': expected 5 values, found 4"),
    (HEADER + "0,x,0,0,0\n", ":2: pedal_torque: 'x': must be a finite number"),
    (HEADER + "0,nan,0,0,0\n", ":2: pedal_torque: 'nan': must be a finite number"),
    (HEADER + "0,1,1.5,0,0\n", ":2: front_brake: 1.5: a brake lever is from 0"),
    (HEADER + "1,0,0,0,0\n1,0,0,0,0\n", ":3: time: 1.0: times must increase strictly"),
])
def test_a_bad_script_is_one_line_naming_file_line_field_and_value(tmp_path: Path, text: str,
                                                                   message: str) -> None:
    path = _script(tmp_path, text)
    with pytest.raises(InputError) as caught:
        load_script(path)
    assert str(caught.value).startswith(str(path))
    assert message in str(caught.value)
    assert "\n" not in str(caught.value)


SETTINGS = LinkSettings()


def test_a_working_rig_with_a_rider_passes_the_sensor_checks() -> None:
    rider = SensorPacket(pedal_torque=80.0, handlebar_angle=-0.4, front_brake=1.0)
    assert sensor_problem(rider, SETTINGS) is None


@pytest.mark.parametrize(("packet", "problem"), [
    (SensorPacket(handlebar_angle=1.2), "beyond the bar's stops"),
    (SensorPacket(pedal_torque=-400.0), "beyond any rider's"),
    (SensorPacket(rear_brake=1.1), "rear_brake lever 1.100 is outside 0..1"),
    (SensorPacket(status=STATUS_EMERGENCY_STOP), "emergency stop"),
])
def test_an_impossible_sensor_value_or_the_emergency_stop_is_a_failsafe(packet: SensorPacket,
                                                                        problem: str) -> None:
    found = sensor_problem(packet, SETTINGS)
    assert found is not None and problem in found


def test_the_watchdog_must_cover_two_packets() -> None:
    assert LinkSettings(rate_hz=100, watchdog=0.02).watchdog == 0.02
    with pytest.raises(ValidationError, match=r"at least two packet periods, 0\.02 s at rate_hz 100"):
        LinkSettings(rate_hz=100, watchdog=0.015)


def test_faults_and_stuck_sensors_are_checked() -> None:
    assert StuckSensor.parse("handlebar_angle=1.4@2") == StuckSensor("handlebar_angle", 1.4, 2.0)
    for text, message in (("angle=1@2", "not a sensor"), ("pedal_torque=1", "NAME=VALUE@SECONDS"),
                          ("pedal_torque=a@1", "must be numbers"), ("pedal_torque=1@-1", "≥ 0")):
        with pytest.raises(InputError, match=message):
            StuckSensor.parse(text)
    with pytest.raises(InputError, match=r"--loss: 1\.0: must be from 0 to 0\.99"):
        Faults(loss=1.0)


@pytest.mark.parametrize(("option", "value", "expected"), [
    ("--seed", "-1", "--seed: -1: must be ≥ 0"),
    ("--duration", "0", "--duration: 0.0: must be > 0 s"),
    ("--duration", "nan", "--duration: nan: must be > 0 s"),
    ("--go-after", "-1", "--go-after: -1.0: must be ≥ 0 s"),
    ("--torque", "0", "--torque: 0.0: must be in (0, "),
])
def test_the_virtual_rig_refuses_a_bad_option_in_one_line(tmp_path: Path, option: str, value: str,
                                                         expected: str) -> None:
    from tests.conftest import run_cli

    done = run_cli("virtual-rig", "--listen", "udp://127.0.0.1:0", "--rig", DEMO_REALTIME,
                   "--duration", "5", option, value, cwd=tmp_path)
    assert done.returncode == 2
    assert done.stderr.startswith(f"bikesim: error: {expected}"), done.stderr
    assert len(done.stderr.strip().splitlines()) == 1, done.stderr
    assert done.stdout == ""


@given(st.lists(st.integers(0, 10_000_000), max_size=200))
def test_the_round_trip_percentiles_are_those_of_the_samples(trips: list[int]) -> None:
    stats = VirtualRigStats(round_trips_ns=trips).as_dict()
    assert stats["round_trips"] == len(trips)
    if trips:
        assert stats["round_trip_p99_us"] == pytest.approx(np.percentile(trips, 99) / 1e3)
        assert stats["round_trip_max_us"] == max(trips) / 1e3
    else:
        assert stats["round_trip_p50_us"] is None


def test_the_operator_sees_the_designed_gap_coming_next() -> None:
    loaded = load_experiment(DEMO_REALTIME)
    gaps = designed_gaps(planned_vehicles(loaded, loaded.trials[0]))
    near = [g for g in gaps if g.lane == "near"]
    # The design: lag 1.0 s, then gaps of 6.0 and 2.0 s (rear to front).
    assert [round(g.length, 9) for g in near] == [1.0, 6.0, 2.0]
    assert [g.opens for g in gaps] == sorted(g.opens for g in gaps)
    assert gap_text(gaps, 0.5) == "gap 1.0 s open in near, 0.5 s left"
    first_gap = near[1]
    before = gap_text(gaps, first_gap.opens - 0.2)
    assert before.startswith("next gap") or "open in far" in before
    assert gap_text(gaps, first_gap.opens + 1.0).startswith("gap")
    assert gap_text(gaps, math.inf) == "no gap left"


def test_a_participants_bar_angle_steers_a_leaning_bicycle_once_the_foot_is_off(tmp_path: Path) -> None:
    loaded = load_experiment(ROOT / "experiments" / "demo-leaning.yaml")
    engage = loaded.steering.engage_speed  # type: ignore[union-attr]
    # Push off at 1 s; hold the bar straight, then turn it 0.02 rad to the left by 4 s.
    script = RiderScript(np.array([0.0, 1.0, 1.001, 3.0, 4.0]),
                         np.array([[0, 0, 0, 0], [0, 0, 0, 0], [40, 0, 0, 0], [40, 0, 0, 0],
                                   [40, 0, 0, 0.02]], dtype=float))
    result = run_trial(loaded, loaded.trials[2], "P01", tmp_path / "leaning.mcap",
                       controls=lambda wiring, dt: ScriptedRider(script, LinkSettings(), dt, wiring))
    assert result.error is None
    state = open_trial(tmp_path / "leaning.mcap").table("/bike/state")
    held = state[state["speed"] < engage]
    assert (held["steer"] == 0.0).all() and (held["lean"] == 0.0).all()  # the foot holds it up
    free = state[(state["speed"] >= engage) & (state["t"] <= 4.0)]
    expected = [script.at(t).handlebar_angle for t in free["t"]]
    # Each logged sample is the bar's angle one tick (1 ms) before: at most 0.02 rad/s · 1 ms.
    assert free["steer"].to_numpy() == pytest.approx(expected, abs=2e-5 + 1e-9)
    assert free["steer"].max() > 0.019


def test_the_operator_view_redraws_one_status_line_four_times_a_second() -> None:
    loaded = load_experiment(DEMO_REALTIME)
    plan = loaded.trials[0]
    stream = io.StringIO()
    view = OperatorView("P01", plan, 1, planned_vehicles(loaded, plan), Pacer(loaded.clock.dt),
                        LinkStats(accepted=5, corrupt=1), stream)
    script = load_script(PUSH_OFF)
    link = loaded.experiment.rig.link  # type: ignore[union-attr]
    result = run_trial(loaded, plan, "P01", None, observers=(view,),
                       controls=lambda wiring, dt: ScriptedRider(script, link, dt, wiring))
    text = stream.getvalue()
    assert text.endswith("\n") and text.count("\n") == 1  # one line, redrawn in place
    frames = [frame.rstrip() for frame in text.strip().split("\r") if frame]
    assert len(frames) == int(result.summary["duration"] / 0.25)
    first = frames[0].split(" | ")
    assert first[:4] == ["P01 · trials trial 1 (1/1)", "waiting", "t   0.2 s",
                         "gap 1.0 s open in near, 0.8 s left"]
    assert first[5] == "link 5 ok, 1 corrupt, 0 disordered, 0 stale polls"
    phases = [frame.split(" | ")[1] for frame in frames]
    assert phases.index("moving") < phases.index("in_lane[0]") < phases.index("in_lane[1]")
    speeds = [float(frame.split(" | ")[4].removesuffix(" m/s")) for frame in frames]
    assert speeds[0] == 0.0 and max(speeds) > 2.0
