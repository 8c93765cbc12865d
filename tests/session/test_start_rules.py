"""Start rules in real time: the traffic waits for a rider settled at the kerb, or for the
operator's Go, and the designed stream then runs from that moment with its gaps exact.

These run in real time (each trial takes its simulated seconds of wall clock), against the
virtual rig in its own process where a rider's controls matter."""

from __future__ import annotations

import socket
import threading
import time
from pathlib import Path
from typing import Any

import pytest

from bikesim.hil.component import ScriptedRider
from bikesim.hil.connect import RigConnection
from bikesim.hil.pacing import Pacer
from bikesim.hil.protocol import DeviceLimits
from bikesim.hil.script import load_script
from bikesim.protocol.load import LoadedExperiment, load_experiment
from bikesim.review.trial import open_trial
from bikesim.session.control import OperatorAbort, SessionControl, UdpGoTrigger
from bikesim.session.trial import TrialResult, run_trial, warm_up
from tests.hil.virtual import PUSH_OFF, virtual_rig
from tests.session.protocols import DEMO_STREAM, protocol_experiment

SUMO_STEP = 0.01  # s, the demo's traffic.step_length
TICK = 0.001  # s, its timestep
SETTLE = 1.0  # s, the protocol's start.settle in these tests
SPEED_BELOW = 0.1  # m/s, its start.speed_below
ROOMY_WATCHDOG = 0.25  # s, as in tests/hil/test_realtime_trial.py: a loaded machine stalls

# A rider who rolls off the kerb at first, brakes to a stop, waits, then rides across.
ROLLING_SCRIPT = """time,pedal_torque,front_brake,rear_brake,handlebar_angle
0.0,25,0,0,0
0.8,25,0,0,0
0.801,0,1,1,0
2.5,0,1,1,0
2.501,0,0,0,0
4.2,0,0,0,0
4.201,30,0,0,0
"""
# A rider who waits at the kerb until the traffic's first vehicles have passed (the Go
# comes 1.5 s in), then rides across: a participant's controls, on the bus (no rig).
WAITING_SCRIPT = """time,pedal_torque,front_brake,rear_brake,handlebar_angle
0.0,0,0,0,0
3.6,0,0,0,0
3.601,30,0,0,0
"""


def _loaded(folder: Path, rule: dict[str, Any]) -> LoadedExperiment:
    return load_experiment(protocol_experiment(folder, {"start": rule, "blocks": [{"name": "main"}]}))


def _designed_lags() -> dict[str, float]:
    return {lane: float(spec["lag"]) for lane, spec in DEMO_STREAM["lanes"].items()}  # type: ignore[index]


def _check_stream_runs_from(summary: dict[str, Any], start: float) -> None:
    """Every lane's achieved lag is the plan's lag after ``start`` [s], its gaps exact."""
    designed = _designed_lags()
    for lane in summary["lanes"]:
        assert lane["lag"]["designed"] == pytest.approx(designed[lane["lane"]] + start, abs=1e-9)
        assert lane["lag"]["achieved"] == pytest.approx(lane["lag"]["designed"], abs=1e-6)
        assert lane["gaps"]["achieved"] == pytest.approx(lane["gaps"]["designed"], abs=1e-6)


def test_a_rider_who_rolls_at_first_gets_no_traffic_until_settled_at_the_kerb(tmp_path: Path) -> None:
    loaded = _loaded(tmp_path, {"rule": "stopped_at_kerb", "settle": SETTLE,
                                "speed_below": SPEED_BELOW})
    plan = loaded.trials_for("P01")[0]
    warm_up(loaded, plan, "P01")
    script = tmp_path / "rolling.csv"
    script.write_text(ROLLING_SCRIPT)
    experiment = loaded.experiment
    assert experiment.rig is not None and experiment.platform is not None
    limits = DeviceLimits.from_rig(experiment.rig, experiment.platform.to_config())
    settings = experiment.rig.link.model_copy(update={"watchdog": ROOMY_WATCHDOG})
    with virtual_rig(tmp_path, "--rider", str(script)) as rig, \
            RigConnection(rig.address, settings, limits) as connection:
        result = run_trial(loaded, plan, "P01", tmp_path / "trial.mcap",
                           pacer=Pacer(loaded.clock.dt), controls=connection.rider)
    assert result.error is None, result.summary["reason"]
    assert result.summary["outcome"] == "cleared"
    view = open_trial(tmp_path / "trial.mcap")
    start = next(e for e in view.events if e["kind"] == "traffic_start")["t"]
    assert view.summary["start"]["waited_s"] == pytest.approx(start)
    state = view.table("/bike/state")
    before = state[state["t"] < start]
    assert before["speed"].max() > 5 * SPEED_BELOW, "the scripted rider did not roll"
    # The rule: at rest (below the threshold) for SETTLE s without a break. The gate
    # samples the speed at SUMO's steps, as the log does here (100 Hz): rest begins at the
    # first sample below the threshold after the last one at or above it.
    last_moving = before[before["speed"] >= SPEED_BELOW]["t"].max()
    assert start - last_moving == pytest.approx(SUMO_STEP + SETTLE, abs=1e-9)
    assert (before[before["t"] > last_moving]["speed"] < SPEED_BELOW).all()
    # No vehicle is on the road before the start, and the stream runs from it.
    assert view.table("/traffic/vehicles")["t"].min() == pytest.approx(start)
    assert all(e["t"] > start for e in view.events if e["kind"] == "vehicle_arrive")
    _check_stream_runs_from(view.summary, start)


class _StartedPacer(Pacer):
    """The real pacer, telling when tick 0 became due (the trial's setup before it, SUMO's
    start among it, takes longer on a loaded machine)."""

    def __init__(self, dt: float) -> None:
        super().__init__(dt)
        self.started = threading.Event()

    def start(self) -> None:
        super().start()
        self.started.set()


def _realtime_go(folder: Path, give_go: Any) -> tuple[TrialResult, float]:
    """A real-time trial of a scripted rider under ``operator_go``; ``give_go(control)``
    runs on a thread of its own once the trial's tick 0 is due and returns when it gave Go.
    Returns the result and the Go's time [s, ``time.monotonic()``] as the giver took it."""
    loaded = _loaded(folder, {"rule": "operator_go", "go_port": None})
    plan = loaded.trials_for("P01")[0]
    warm_up(loaded, plan, "P01")
    script = folder / "waiting.csv"
    script.write_text(WAITING_SCRIPT)
    rider, link = load_script(script), loaded.experiment.rig.link  # type: ignore[union-attr]
    control = SessionControl()
    pacer = _StartedPacer(loaded.clock.dt)
    given: list[float] = []

    def give_once_started() -> None:
        if pacer.started.wait(timeout=60.0):
            given.append(give_go(control))

    giver = threading.Thread(target=give_once_started)
    giver.start()
    result = run_trial(loaded, plan, "P01", folder / "trial.mcap", pacer=pacer,
                       controls=lambda wiring, dt: ScriptedRider(rider, link, dt, wiring),
                       control=control)
    giver.join()
    assert given, "the trial's tick 0 never came"
    return result, given[0]


def _check_started_within_a_step_of_go(result: TrialResult, go_monotonic: float) -> None:
    assert result.error is None, result.summary["reason"]
    assert result.summary["outcome"] == "cleared"
    assert result.path is not None
    view = open_trial(result.path)
    start = next(e for e in view.events if e["kind"] == "traffic_start")["t"]
    record = view.summary["start"]
    assert record["rule"] == "operator_go" and record["met"] == "operator's Go"
    # The Go on the trial's clock: tick k is due at tick0 + k·dt on the monotonic clock.
    go_at = go_monotonic - record["tick0_monotonic_s"]
    assert go_at > 1.0, "the Go came before the trial had run a second"
    # The first traffic step after the Go starts the traffic: within one SUMO step, and
    # the loop's own lateness (a tick starts up to lateness_max after it is due).
    late = result.summary["realtime"]["lateness_max"]
    assert 0.0 <= start - go_at <= SUMO_STEP + TICK + late, (start - go_at, late)
    _check_stream_runs_from(view.summary, start)


def test_operator_go_from_another_thread_starts_the_traffic_within_one_sumo_step(
        tmp_path: Path) -> None:
    def go_later(control: SessionControl) -> float:
        time.sleep(1.5)
        now = time.monotonic()
        control.go()
        return now

    result, go_monotonic = _realtime_go(tmp_path, go_later)
    # The Go the control recorded is the giver's, to the microsecond.
    assert result.summary["start"]["go_monotonic_s"] == pytest.approx(go_monotonic, abs=1e-3)
    _check_started_within_a_step_of_go(result, result.summary["start"]["go_monotonic_s"])


def test_a_udp_datagram_is_a_go(tmp_path: Path) -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]

    def trigger_later(control: SessionControl) -> float:
        with UdpGoTrigger(port, control.go), \
                socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sender:
            time.sleep(1.5)
            now = time.monotonic()
            sender.sendto(b"go", ("127.0.0.1", port))
            # The trigger's socket stays open until its thread has given the Go.
            while (control.last_go or 0.0) < now:
                time.sleep(0.001)
            return now

    result, sent = _realtime_go(tmp_path, trigger_later)
    go = result.summary["start"]["go_monotonic_s"]
    assert 0.0 <= go - sent < 0.05  # the datagram's trip and the receiving thread's wake-up
    _check_started_within_a_step_of_go(result, go)


def test_the_synthetic_rider_meets_the_rule_at_once_in_real_time_and_the_file_says_so(
        tmp_path: Path) -> None:
    loaded = _loaded(tmp_path, {"rule": "operator_go"})
    plan = loaded.trials_for("P01")[0]
    simulated = run_trial(loaded, plan, "P01", None)
    assert simulated.summary["start"]["met"] == "at once (simulated)"
    warm_up(loaded, plan, "P01")
    paced = run_trial(loaded, plan, "P01", tmp_path / "trial.mcap", pacer=Pacer(loaded.clock.dt),
                      control=SessionControl())  # no Go is ever given
    assert paced.summary["start"]["met"] == "at once (synthetic rider)"
    assert paced.summary["start"]["waited_s"] == 0.0
    assert paced.summary["outcome"] == simulated.summary["outcome"] == "cleared"
    _check_stream_runs_from(paced.summary, 0.0)


def test_a_udp_go_port_in_use_is_refused_in_one_line(tmp_path: Path) -> None:
    from bikesim.errors import InputError

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as taken:
        taken.bind(("0.0.0.0", 0))
        port = taken.getsockname()[1]
        with pytest.raises(InputError, match=r"start\.go_port"), UdpGoTrigger(port, lambda: None):
            pass


def test_the_operators_abort_takes_the_failsafes_path(tmp_path: Path) -> None:
    loaded = _loaded(tmp_path, {"rule": "stopped_at_kerb", "settle": 0.0})
    plan = loaded.trials_for("P01")[0]
    warm_up(loaded, plan, "P01")
    experiment = loaded.experiment
    assert experiment.rig is not None and experiment.platform is not None
    limits = DeviceLimits.from_rig(experiment.rig, experiment.platform.to_config())
    settings = experiment.rig.link.model_copy(update={"watchdog": ROOMY_WATCHDOG})
    control = SessionControl()
    abort_at = 3.5  # s into the trial: the rider pushed off at 2 s and the platform moved
    with virtual_rig(tmp_path, "--rider", str(PUSH_OFF)) as rig, \
            RigConnection(rig.address, settings, limits) as connection:
        asked: list[float] = []

        def abort() -> None:
            asked.append(time.monotonic())
            control.abort_trial()

        threading.Timer(abort_at, abort).start()
        result = run_trial(loaded, plan, "P01", tmp_path / "trial.mcap",
                           pacer=Pacer(loaded.clock.dt), controls=connection.rider, control=control)
    assert isinstance(result.error, OperatorAbort)
    view = open_trial(tmp_path / "trial.mcap")  # finished and readable
    assert view.summary["outcome"] == "aborted"
    assert view.summary["reason"] == "OperatorAbort: aborted by the operator"
    # The trial ends at the first traffic step after the abort (the gate looks at each).
    asked_at = asked[0] - view.summary["start"]["tick0_monotonic_s"]
    late = view.summary["realtime"]["lateness_max"]
    assert 0.0 <= view.summary["duration"] - asked_at <= SUMO_STEP + TICK + late
    # As after the watchdog: after the last answer to a sensor packet no torque at all,
    # the platform brought home, then the failsafe command.
    commands = rig.commands
    last_answer = max(i for i, c in enumerate(commands) if not c["flags"] and c["pedal_brake_torque"])
    after = commands[last_answer + 1:]
    assert after and after[-1]["flags"] == 1
    homing = [c for c in after if not c["flags"]]
    assert all(c["pedal_brake_torque"] == c["pedal_motor_torque"] == c["handlebar_torque"] == 0.0
               for c in homing)
    actuators = len(experiment.platform.to_config().actuator_limits())
    assert max(abs(x) for x in homing[0]["platform_setpoints"][:actuators]) > 1e-4
    assert homing[-1]["platform_setpoints"][:actuators] == [0.0] * actuators
