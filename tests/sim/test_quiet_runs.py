"""Quiet runs change nothing: a trial advanced in compiled runs between the ticks where
anything else steps writes the same file, message by message, as one stepped tick by tick."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from mcap.reader import make_reader

from bikesim.foundation.geometry import RiderPath
from bikesim.foundation.signal_names import (
    RIDER_FRONT_BRAKE_FORCE,
    RIDER_LEAN_TORQUE,
    RIDER_PEDAL_TORQUE,
    RIDER_REAR_BRAKE_FORCE,
    RIDER_STEER_TORQUE,
    RIDER_UPRIGHT_SUPPORT,
)
from bikesim.protocol.load import load_experiment
from bikesim.session.trial import run_trial
from bikesim.sim.component import QuietLimits
from bikesim.sim.master import Master
from bikesim.vehicles.bicycle import BicycleLongitudinal, WhippleBicycle
from bikesim.vehicles.lateral import WhippleLateral
from bikesim.vehicles.longitudinal import PRESETS
from bikesim.vehicles.motorcycle_vehicle import MotorcycleVehicle
from bikesim.vehicles.whipple import meijaard2007
from tests.sim.test_master import make_context

ROOT = Path(__file__).resolve().parents[2]


def messages(path: Path) -> list[tuple[str, int, bytes]]:
    with path.open("rb") as stream:
        return [(channel.topic, message.log_time, message.data)
                for _schema, channel, message in make_reader(stream).iter_messages()]


@pytest.mark.parametrize(("experiment", "bicycle"), [
    ("demo.yaml", BicycleLongitudinal), ("critical-gap-recovery.yaml", BicycleLongitudinal),
    ("demo-platform.yaml", WhippleBicycle), ("demo-motorcycle.yaml", MotorcycleVehicle)])
def test_a_trial_in_quiet_runs_writes_the_file_a_trial_stepped_tick_by_tick_writes(
        experiment: str, bicycle: type[BicycleLongitudinal | MotorcycleVehicle], tmp_path: Path,
        monkeypatch: pytest.MonkeyPatch) -> None:
    loaded = load_experiment(ROOT / "experiments" / experiment)
    plan = loaded.trials[0]
    participant = loaded.experiment.participants[0]
    advanced: list[int] = []
    steps: list[int] = []
    advance_quietly, step = bicycle.advance_quietly, bicycle.step

    def counted_run(self: BicycleLongitudinal | MotorcycleVehicle, tick: int, ticks: int,
                    limits: QuietLimits) -> int:
        done = advance_quietly(self, tick, ticks, limits)
        advanced.append(done)
        return done

    def counted_step(self: BicycleLongitudinal | MotorcycleVehicle, tick: int) -> None:
        steps.append(tick)
        step(self, tick)

    monkeypatch.setattr(bicycle, "advance_quietly", counted_run)
    monkeypatch.setattr(bicycle, "step", counted_step)
    monkeypatch.setattr(Master, "uses_quiet_runs", False)
    stepped = run_trial(loaded, plan, participant, tmp_path / "stepped.mcap")
    stepped_ticks = len(steps)
    assert not advanced
    steps.clear()
    monkeypatch.setattr(Master, "uses_quiet_runs", True)
    quiet = run_trial(loaded, plan, participant, tmp_path / "quiet.mcap")
    # Every tick the bicycle stepped is stepped or advanced quietly, and most of a
    # crossing's ticks are quiet: only the bicycle and the detector step at them.
    assert len(steps) + sum(advanced) == stepped_ticks
    print(f"{experiment}: {sum(advanced)} of {stepped_ticks} ticks advanced quietly")
    assert sum(advanced) > stepped_ticks / 2
    assert stepped.summary == quiet.summary
    assert messages(tmp_path / "quiet.mcap") == messages(tmp_path / "stepped.mcap")


def _held_at_the_kerb(bike: BicycleLongitudinal) -> BicycleLongitudinal:
    """``bike`` started at rest with the rider pushing the pedals and the brakes holding it."""
    ctx = make_context()
    bus = ctx.bus
    bus[RIDER_PEDAL_TORQUE] = 30.0
    bus[RIDER_FRONT_BRAKE_FORCE] = bus[RIDER_REAR_BRAKE_FORCE] = 1e4
    bus[RIDER_LEAN_TORQUE] = bus[RIDER_STEER_TORQUE] = 0.0
    bus[RIDER_UPRIGHT_SUPPORT] = True
    bike.period_ticks = 1
    bike.start(ctx)
    return bike


@pytest.mark.parametrize("leans", [False, True])
def test_a_quiet_run_leaves_a_tick_that_ends_at_a_standstill_to_the_step(leans: bool) -> None:
    # The step decides from two standing ticks whether a later one may rest, so a run
    # beside a resting detector (whose front-stands-still limit such ticks keep) must not
    # take them; stepped, they leave the same bicycle either way.
    path = RiderPath(0.0, 0.0, math.pi / 2)
    params = PRESETS["Hank24in"]

    def held() -> BicycleLongitudinal:
        if leans:
            return _held_at_the_kerb(WhippleBicycle(params, path, 0.001,
                                                    WhippleLateral(meijaard2007()), length=1.7))
        return _held_at_the_kerb(BicycleLongitudinal(params, path, 0.001))

    still = QuietLimits(math.inf, math.inf, 1.7, math.inf, still=True)
    quiet, stepped = held(), held()
    assert quiet.advance_quietly(0, 10, still) == 0
    for tick in range(10):
        stepped.step(tick)
    assert stepped.speed == 0.0 and stepped.s == 0.0
