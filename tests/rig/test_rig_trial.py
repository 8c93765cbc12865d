"""The rig's pedal and handlebar units in real trials: between the rider and the bicycle,
exact in their ideal configuration, logged, measured, and refused at load when wrong."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

import jsonschema
import numpy as np
import pytest

from bikesim.protocol.load import LoadedExperiment, load_experiment
from bikesim.record.mcap import read_trial
from bikesim.rig.pedals.flywheel_drag import FlywheelDragParams
from bikesim.rig.settings import RigSettings
from bikesim.session.trial import run_trial
from tests.conftest import DEMO, ROOT, run_cli
from tests.protocol.test_bad_input import assert_one_line_error, replace_once
from tests.rig.conftest import validate_channels

DEMO_RIG = ROOT / "experiments" / "demo-rig.yaml"
LEANING = ROOT / "experiments" / "demo-leaning.yaml"


def with_rig(loaded: LoadedExperiment, rig: dict[str, Any] | None) -> LoadedExperiment:
    settings = None if rig is None else RigSettings.model_validate(rig)
    return dataclasses.replace(loaded, experiment=loaded.experiment.model_copy(
        update={"rig": settings}))


def speeds(loaded: LoadedExperiment, path: Path) -> np.ndarray:
    result = run_trial(loaded, loaded.trials[0], str(loaded.experiment.participants[0]), path)
    assert result.error is None and result.summary["outcome"] == "cleared"
    return np.array([m["speed"] for _t, m in read_trial(path).topic("/bike/state")])


@pytest.fixture(scope="module")
def demo() -> LoadedExperiment:
    return load_experiment(DEMO)


@pytest.fixture(scope="module")
def alone(demo: LoadedExperiment, tmp_path_factory: pytest.TempPathFactory) -> np.ndarray:
    return speeds(demo, tmp_path_factory.mktemp("alone") / "trial.mcap")


@pytest.mark.parametrize("unit", ["motor_generator", "servo_brake"])
def test_an_ideal_pedal_unit_in_the_loop_is_the_bicycle_alone(
        demo: LoadedExperiment, alone: np.ndarray, tmp_path: Path, unit: str) -> None:
    """Same speed at every logged sample, to 1e-6 m/s, as the trial without the rig."""
    rigged = speeds(with_rig(demo, {"pedal": {"unit": unit, "ideal": True}}), tmp_path / "t.mcap")
    assert alone.max() > 3.0  # the rider crossed
    np.testing.assert_allclose(rigged, alone, rtol=0, atol=1e-6)


def test_an_ideal_flywheel_emulating_the_riders_mass_is_the_bicycle_alone(
        demo: LoadedExperiment, tmp_path: Path) -> None:
    """The flywheel makes the speed; with a mass on its gear grid (gear 7 here) and an ideal
    servo the bicycle moves as the model alone does."""
    assert demo.bicycle is not None
    emulated = FlywheelDragParams(gear=7).emulated_mass(demo.bicycle.wheel_radius)
    bicycle = demo.bicycle.with_overrides(rider_mass=emulated - demo.bicycle.bike_mass)
    assert bicycle.effective_mass == pytest.approx(emulated, rel=1e-12)
    matched = dataclasses.replace(demo, bicycle=bicycle)
    alone = speeds(matched, tmp_path / "alone.mcap")
    rigged = speeds(with_rig(matched, {"pedal": {"unit": "flywheel_drag", "gear": 7, "ideal": True}}),
                    tmp_path / "rig.mcap")
    np.testing.assert_allclose(rigged, alone, rtol=0, atol=1e-6)


def test_a_realistic_unit_is_not_the_bicycle_alone(demo: LoadedExperiment, alone: np.ndarray,
                                                   tmp_path: Path) -> None:
    rigged = speeds(with_rig(demo, {"pedal": {"unit": "servo_brake"}}), tmp_path / "t.mcap")
    assert np.abs(rigged - alone).max() > 1e-3


@pytest.fixture(scope="module")
def hank_trial(tmp_path_factory: pytest.TempPathFactory) -> tuple[LoadedExperiment, Path, Any]:
    loaded = load_experiment(DEMO_RIG)
    path = tmp_path_factory.mktemp("hank") / "trial-001.mcap"
    result = run_trial(loaded, loaded.trials[0], "P01", path)
    assert result.error is None
    return loaded, path, result.summary


def test_on_hanks_rig_the_bicycle_moves_at_the_flywheels_reported_speed(
        hank_trial: tuple[LoadedExperiment, Path, Any]) -> None:
    _loaded, path, summary = hank_trial
    trial = read_trial(path)
    bike = dict(trial.topic("/bike/state"))
    pedal = dict(trial.topic("/rig/pedal"))
    assert len(pedal) == len(bike) > 1000  # every logging period
    for stamp, message in pedal.items():
        assert message["unit"] == "flywheel_drag"
        assert bike[stamp]["speed"] == message["reported_speed"]
    moving = [m for m in pedal.values() if m["speed"] > 1.0]
    assert moving, "the rider crossed on the flywheel"
    # The rendering computer hears of the speed 20 ms and up to one 21 ms loop late.
    assert all(m["reported_speed"] < m["speed"] for m in moving if m["drive_torque"] > 0)
    assert summary["outcome"] == "cleared"


def test_the_summary_holds_each_units_fidelity(hank_trial: tuple[LoadedExperiment, Path, Any]) -> None:
    loaded, _path, summary = hank_trial
    pedal = summary["rig_pedal"]
    assert loaded.bicycle is not None
    assert pedal["unit"] == "flywheel_drag" and "rig_handlebar" not in summary
    assert pedal["emulated_mass"] == pytest.approx(
        FlywheelDragParams(gear=7).emulated_mass(loaded.bicycle.wheel_radius), rel=1e-12)
    assert pedal["intended_mass"] == pytest.approx(loaded.bicycle.effective_mass)
    # The drag servo follows the drag it is asked for, not perfectly; the speed the model
    # receives lags the flywheel's.
    assert 0 < pedal["rms_torque_error"] < pedal["rms_desired_torque"]
    assert 0 < pedal["rms_speed_error"] < 0.1
    assert pedal["saturated_time"] == 0.0
    assert pedal["estimator_rms_error"] is None  # Hank estimates nothing


def test_the_rig_channels_validate_against_their_schemas(
        hank_trial: tuple[LoadedExperiment, Path, Any]) -> None:
    _loaded, path, _summary = hank_trial
    validators, seen = validate_channels(path, ["/rig/pedal"])
    assert min(seen.values()) > 1000
    with pytest.raises(jsonschema.ValidationError):
        validators["/rig/pedal"].validate({"unit": "flywheel_drag"})


def test_a_leaning_bicycle_is_balanced_through_sjtus_handlebar(tmp_path: Path) -> None:
    """The synthetic rider's hands on the SJTU force-display handlebar, which renders the
    Whipple model's required steer torque and steers it by the angle it measures."""
    loaded = with_rig(load_experiment(LEANING), {"pedal": {"unit": "motor_generator"},
                                                 "handlebar": {"unit": "dc_motor"}})
    result = run_trial(loaded, loaded.trials[0], "P01", tmp_path / "t.mcap")
    assert result.error is None and result.summary["outcome"] == "cleared"
    trial = read_trial(tmp_path / "t.mcap")
    lean = max(abs(m["lean"]) for _t, m in trial.topic("/bike/state"))
    assert lean < math.radians(5.0)
    bar = trial.topic("/rig/handlebar")
    assert max(abs(m["required_torque"]) for _t, m in bar) > 0.01  # it rendered the model
    handlebar = result.summary["rig_handlebar"]
    assert handlebar["unit"] == "dc_motor" and handlebar["rms_desired_torque"] > 0
    assert handlebar["intended_inertia"] > 0
    _validators, seen = validate_channels(tmp_path / "t.mcap", ["/rig/handlebar"])
    assert seen["/rig/handlebar"] == len(bar) > 1000


def edited_copy(source: Path, folder: Path, *edits: tuple[str, str]) -> Path:
    """``source`` written into ``folder`` with each (old, new) edit made once, its scenario
    named by absolute path so that the copy loads from there."""
    text = source.read_text(encoding="utf-8").replace(
        "scenario: traffic/two-lane-street", f"scenario: {ROOT / 'traffic' / 'two-lane-street'}")
    for old, new in edits:
        text = replace_once(text, old, new)
    path = folder / "edited.yaml"
    path.write_text(text, encoding="utf-8")
    return path


def test_a_handlebar_on_a_bicycle_that_does_not_lean_is_refused(tmp_path: Path) -> None:
    """Nothing steers a bicycle without bicycle.lateral: every field of the unit would be
    accepted and change nothing."""
    bad = edited_copy(DEMO_RIG, tmp_path, ("\ntrials:", "\n  handlebar: {unit: passive_spring}\ntrials:"))
    assert_one_line_error(run_cli("validate", bad, cwd=tmp_path), "rig.handlebar",
                          "a handlebar unit steers a leaning bicycle (bicycle.lateral)")


# --- bad configuration -------------------------------------------------------------------

@pytest.mark.parametrize(("old", "new", "parts"), [
    ("    gear: 7 ", "    gear: 12 ", ("rig.pedal.gear", "gear 12 is out of range",
                                      "gears 1 to 11")),
    ("    gear: 7 ", "    gear: 7\n    flywheel_inertia: -0.1\n   ",
     ("rig.pedal.flywheel_inertia", "-0.1", "greater than 0")),
    ("    gear: 7 ", "    gear: 7\n    torque_limit: 0\n   ",
     ("rig.pedal.torque_limit", "greater than 0")),
    ("    gear: 7 ", "    gear: 7\n    timing: {loop_period: 0.0215}\n   ",
     ("rig.pedal.timing.loop_period", "whole number of the master's 1 ms ticks")),
])
def test_bad_rig_configuration_is_one_line(tmp_path: Path, old: str, new: str,
                                           parts: tuple[str, ...]) -> None:
    text = DEMO_RIG.read_text(encoding="utf-8").replace(
        "scenario: traffic/two-lane-street", f"scenario: {ROOT / 'traffic' / 'two-lane-street'}")
    bad = tmp_path / "bad.yaml"
    bad.write_text(replace_once(text, old, new), encoding="utf-8")
    for verb in ("validate", "run"):
        result = run_cli(verb, bad, *(("--out", tmp_path / "out") if verb == "run" else ()),
                         cwd=tmp_path)
        assert_one_line_error(result, str(bad), *parts)
    assert not (tmp_path / "out").exists()


def test_a_handlebar_with_steering_by_torque_is_refused(tmp_path: Path) -> None:
    bad = edited_copy(LEANING, tmp_path, ("\nrider:", "\nrig:\n  handlebar: {unit: dc_motor}\nrider:"))
    assert_one_line_error(run_cli("validate", bad, cwd=tmp_path), "bicycle.lateral.steer_input",
                          "a handlebar unit steers the bicycle by the angle it measures")


def test_a_handlebar_with_steering_by_angle_is_accepted(tmp_path: Path) -> None:
    loaded = load_experiment(edited_copy(
        LEANING, tmp_path, ("steer_input: torque", "steer_input: angle"),
        ("\nrider:", "\nrig:\n  handlebar: {unit: dc_motor}\nrider:")))
    assert loaded.experiment.bicycle is not None and loaded.experiment.bicycle.lateral is not None
    assert loaded.experiment.bicycle.lateral.steer_input == "angle"


def test_review_prints_the_rigs_fidelity(hank_trial: tuple[LoadedExperiment, Path, Any]) -> None:
    _loaded, path, summary = hank_trial
    done = run_cli("review", path)
    assert done.returncode == 0, done.stderr
    assert "rig and platform fidelity" in done.stdout
    assert "emulated_mass [kg]" in done.stdout and "rms_speed_error [m/s]" in done.stdout
    assert f"{summary['rig_pedal']['emulated_mass']:.6g}" in done.stdout
