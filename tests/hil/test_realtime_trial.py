"""Real-time trials end to end: the lockstep loop paced at 1 kHz, the device link on
loopback, and ``bikesim virtual-rig`` in its own process at 500 Hz, with and without faults.

These run in real time (a trial takes its simulated seconds of wall clock). Their bounds
are the link's own: a packet every 2 ms, used at the next 1 ms tick.
"""

from __future__ import annotations

import math
import socket
from functools import cache
from itertools import pairwise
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
from bikesim.session.trial import TrialResult, run_trial
from tests.conftest import run_cli
from tests.hil.virtual import DEMO_REALTIME, PUSH_OFF, RigProcess, virtual_rig
from tests.rig.conftest import validate_channels

LINK_PERIOD = 1 / 500  # s, the experiment's rig.link.rate_hz
TICK = 1e-3  # s, its timestep
# The link delays the controls by at most: the rig's wait for its next send (a link
# period) after the trial's first command starts its clock, the wait for the loop's next
# tick (one tick) and the loopback transit, taken as one more tick on a loaded machine.
LINK_LAG = LINK_PERIOD + 2 * TICK
TIMES = ("start_moving", "start_delay", "duration")
LANE_TIMES = ("entry", "exit")
SUMO_STEP = 0.01  # s, the experiment's traffic.step_length
CLOSING_SPEED = 11.2 + 5.0  # m/s: the cars' speed and more than the bicycle's top speed


@cache
def _loaded() -> LoadedExperiment:
    return load_experiment(DEMO_REALTIME)


@pytest.fixture(scope="module")
def simulated(tmp_path_factory: pytest.TempPathFactory) -> TrialResult:
    """The trial in simulated mode with the script on the bus; it also loads the compiled
    kernels before any trial is paced, as ``bikesim run --realtime`` warms up."""
    loaded = _loaded()
    link = loaded.experiment.rig.link  # type: ignore[union-attr]
    script = load_script(PUSH_OFF)
    return run_trial(loaded, loaded.trials[0], "P01", tmp_path_factory.mktemp("simulated") / "trial.mcap",
                     controls=lambda wiring, dt: ScriptedRider(script, link, dt, wiring))


# A shared machine can stall a process for tens of milliseconds now and then; a test of
# anything but the watchdog gives it room, so that such a stall is not taken for a rig gone
# silent. The watchdog's own test keeps the experiment's 50 ms.
ROOMY_WATCHDOG = 0.25  # s
# The tests that keep the 50 ms watchdog run again when a stall of the machine, measured by
# the run itself, fired it before the fault they inject: up to this many runs in all.
MACHINE_ATTEMPTS = 3


def _realtime(folder: Path, rig: RigProcess, *, watchdog: float = ROOMY_WATCHDOG) -> TrialResult:
    loaded = _loaded()
    experiment = loaded.experiment
    assert experiment.rig is not None and experiment.platform is not None
    limits = DeviceLimits.from_rig(experiment.rig, experiment.platform.to_config())
    settings = experiment.rig.link.model_copy(update={"watchdog": watchdog})
    with RigConnection(rig.address, settings, limits) as connection:
        return run_trial(loaded, loaded.trials[0], "P01", folder / "realtime.mcap",
                         pacer=Pacer(loaded.clock.dt), controls=connection.rider)


def _lag(summary: dict[str, Any], rig: RigProcess) -> tuple[float, str]:
    """How late the link may deliver the controls in this run [s], and why: its own lag and
    what the run measured of a stall of the shared machine, the loop's latest tick and the
    rig's latest packet (both near 0 on a quiet machine)."""
    loop, sent = summary["realtime"]["lateness_max"], rig.stats["send_late_max_ns"] / 1e9
    return LINK_LAG + loop + sent, f"loop's latest tick {loop * 1e3:.3f} ms, rig's {sent * 1e3:.3f} ms"


def _active(commands: list[dict[str, Any]]) -> list[dict[str, Any]]:
    return [c for c in commands if not c["flags"]]


def test_a_realtime_trial_on_the_virtual_rig_matches_the_simulated_one(
        tmp_path: Path, simulated: TrialResult) -> None:
    with virtual_rig(tmp_path, "--rider", str(PUSH_OFF)) as rig:
        realtime = _realtime(tmp_path, rig)
    assert realtime.error is None
    s, r = simulated.summary, realtime.summary
    assert s["outcome"] == r["outcome"] == "cleared"
    assert r["accepted_gap"] == s["accepted_gap"]
    # The link can only delay the rider, by at most its lag.
    lag, why = _lag(r, rig)
    for name in TIMES:
        assert 0.0 <= r[name] - s[name] <= lag, (name, r[name] - s[name], why)
    for lane_s, lane_r in zip(s["lanes"], r["lanes"], strict=True):
        for name in LANE_TIMES:
            assert 0.0 <= lane_r[name] - lane_s[name] <= lag, (lane_s["lane"], name, why)
        assert lane_r["time_to_spare"] == pytest.approx(lane_s["time_to_spare"], abs=lag), why
        # The closest approach is found at SUMO's steps: the closing speed (the car's
        # 11.2 m/s and the bicycle's) times a step and the lag bounds what a shift moves it.
        assert lane_r["min_distance"]["value"] == pytest.approx(lane_s["min_distance"]["value"],
                                                                abs=CLOSING_SPEED * (SUMO_STEP + lag)), why
        assert lane_r["gaps"] == lane_s["gaps"]
    link = r["rig_link"]
    assert link["accepted"] > 0.9 * r["duration"] / LINK_PERIOD, link
    assert (link["corrupt"], link["limited"], link["non_finite"]) == (0, 0, 0), link
    # Loopback loses nothing itself: a packet goes missing only when the buffer of one end
    # refused it (this loop fell behind, or the rig's send buffer was full), which both count.
    assert link["lost"] <= link["overflowed"] + rig.stats["unsent"], (link, rig.stats)
    assert r["realtime"]["ticks"] == realtime.ticks
    # The rig rendered the road's resistance and the platform moved.
    active = _active(rig.commands)
    assert max(c["pedal_brake_torque"] for c in active) > 0.0
    assert max(abs(x) for c in active for x in c["platform_setpoints"]) > 1e-4
    # Nearly every command the loop sent answered a sensor packet the rig had sent. (A
    # loaded machine can let two packets arrive between two commands; the older then has
    # no answer of its own, so the round trips are counted against the commands.)
    assert rig.stats["round_trips"] > 0.9 * link["sent"], (link, rig.stats)
    # The file is the same file as in simulated mode, with the timing beside it.
    view = open_trial(realtime.path)  # type: ignore[arg-type]
    assert view.summary["outcome"] == "cleared"
    assert view.table("/bike/state")["speed"].max() < CLOSING_SPEED - 11.2
    _, seen = validate_channels(realtime.path, ["/hil/timing", "/bike/state", "/platform/actuators"])  # type: ignore[arg-type]
    assert min(seen.values()) > 0


@pytest.mark.usefixtures("simulated")
def test_silence_fires_the_watchdog_zeroes_the_commands_and_homes_the_platform(tmp_path: Path) -> None:
    silent_at = 3.0  # s into the trial, a second after pushing off: the platform has moved
    watchdog = _loaded().experiment.rig.link.watchdog  # type: ignore[union-attr]
    stalls = []
    for attempt in range(MACHINE_ATTEMPTS):
        folder = tmp_path / f"attempt-{attempt}"
        folder.mkdir()
        with virtual_rig(folder, "--rider", str(PUSH_OFF), "--silent-after", str(silent_at)) as rig:
            result = _realtime(folder, rig, watchdog=watchdog)
        if result.summary["duration"] > silent_at - 0.01:
            break
        # The watchdog fired before the injected silence. That is right only if the run
        # measured a gap as long, the shared machine holding up the loop or the rig; then
        # the fault was not what was tested, and the run is repeated.
        lag, why = _lag(result.summary, rig)
        assert lag - LINK_LAG >= watchdog - LINK_PERIOD, f"an early failsafe with no stall: {why}"
        stalls.append(why)
    else:
        pytest.fail(f"every attempt was cut short by a stall of the machine: {stalls}")
    summary = result.summary
    assert summary["outcome"] == "aborted"
    assert "watchdog 50 ms" in summary["reason"]
    view = open_trial(result.path)  # type: ignore[arg-type]
    assert view.summary["outcome"] == "aborted"
    failsafe = next(e for e in view.events if e["kind"] == "link_failsafe")
    # Fired within 60 ms of the last valid packet, so within 60 ms of the silence.
    assert failsafe["since_last_valid"] <= 0.060
    lag, why = _lag(summary, rig)
    assert summary["duration"] == pytest.approx(silent_at, abs=0.060 + lag), why
    # What reached the rig after the last answer to a sensor packet: no torque at all, and
    # the platform on its way home within its limits, then the failsafe.
    commands = rig.commands
    last_answer = max(i for i, c in enumerate(commands) if not c["flags"] and c["pedal_brake_torque"])
    after = commands[last_answer + 1:]
    assert after and after[-1]["flags"] == 1
    homing = _active(after)
    assert all(c["pedal_brake_torque"] == c["pedal_motor_torque"] == c["handlebar_torque"] == 0.0
               for c in homing)
    limits = _loaded().experiment.platform.to_config().actuator_limits()  # type: ignore[union-attr]
    period = _loaded().experiment.platform.period  # type: ignore[union-attr]
    setpoints = [c["platform_setpoints"][:len(limits)] for c in homing]
    assert max(abs(x) for x in setpoints[0]) > 1e-4  # it had somewhere to come home from
    assert setpoints[-1] == [0.0] * len(limits)
    for before, now in pairwise(setpoints):  # the hold at the abort, then the return home
        for a, b, limit in zip(before, now, limits, strict=True):
            assert abs(b - a) / period <= limit.max_velocity * (1 + 1e-6) + 1e-6
    assert result.error is not None


def test_corrupt_packets_are_counted_and_refused_and_the_trial_goes_on(tmp_path: Path,
                                                                      simulated: TrialResult) -> None:
    with virtual_rig(tmp_path, "--rider", str(PUSH_OFF), "--corrupt", "0.05", "--seed", "3") as rig:
        result = _realtime(tmp_path, rig)
    assert result.summary["outcome"] == "cleared"
    link = result.summary["rig_link"]
    assert link["corrupt"] > 0
    # Every packet the rig spoiled in the trial was refused: none was used.
    assert link["corrupt"] <= rig.stats["corrupted"]
    assert link["lost"] == 0
    lag, why = _lag(result.summary, rig)
    assert result.summary["duration"] == pytest.approx(simulated.summary["duration"], abs=lag), why


def test_ten_percent_packet_loss_completes_with_the_loss_recorded(tmp_path: Path,
                                                                 simulated: TrialResult) -> None:
    with virtual_rig(tmp_path, "--rider", str(PUSH_OFF), "--loss", "0.1", "--seed", "5") as rig:
        result = _realtime(tmp_path, rig)
    assert result.summary["outcome"] == "cleared"
    link = result.summary["rig_link"]
    # Every packet the rig withheld in the trial is counted lost. Loopback loses nothing
    # itself: any other loss is one that a full buffer at one end refused, and counted.
    withheld = [seq for seq in rig.stats["dropped_seqs"] if link["first_seq"] <= seq <= link["last_seq"]]
    sent = link["last_seq"] - link["first_seq"] + 1
    assert 0 < len(withheld) <= link["lost"], link
    assert link["lost"] <= len(withheld) + link["overflowed"] + rig.stats["unsent"], (link, rig.stats)
    assert link["loss_share"] == pytest.approx(link["lost"] / sent)
    assert 0.05 < len(withheld) / sent < 0.15  # the rig drew about a tenth
    assert open_trial(result.path).summary["rig_link"]["lost"] == link["lost"]  # type: ignore[arg-type]
    # A lost packet delays the controls by one more link period, now and then.
    lag, why = _lag(result.summary, rig)
    assert result.summary["duration"] == pytest.approx(simulated.summary["duration"],
                                                       abs=lag + 2 * LINK_PERIOD), why


@pytest.mark.usefixtures("simulated")
def test_a_sensor_stuck_beyond_the_bars_stops_is_a_failsafe(tmp_path: Path) -> None:
    with virtual_rig(tmp_path, "--rider", str(PUSH_OFF), "--stuck", "handlebar_angle=1.4@2.5") as rig:
        result = _realtime(tmp_path, rig)
    assert result.summary["outcome"] == "aborted"
    assert "beyond the bar's stops" in result.summary["reason"]
    lag, why = _lag(result.summary, rig)
    assert result.summary["duration"] == pytest.approx(2.5, abs=lag), why
    assert rig.commands[-1]["flags"] == 1


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind(("127.0.0.1", 0))
        port: int = probe.getsockname()[1]
        return port


@pytest.mark.parametrize("address", ["udp://no-such-rig.invalid:9000", "tcp://127.0.0.1:9000",
                                     "silent"])
def test_a_rig_that_cannot_be_reached_is_one_line_and_exit_2_before_any_trial(
        tmp_path: Path, address: str) -> None:
    if address == "silent":
        address = f"udp://127.0.0.1:{_free_udp_port()}"  # nothing listens there
    done = run_cli("run", DEMO_REALTIME, "--realtime", "--rig", address, "--out", tmp_path)
    assert done.returncode == 2, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"bikesim: error: --rig: {address!r}: "), lines
    assert not any(tmp_path.iterdir())  # no session, no trial file


def test_a_rig_address_that_cannot_be_bound_is_one_line_and_exit_2(tmp_path: Path) -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as taken:
        taken.bind(("127.0.0.1", 0))
        port = taken.getsockname()[1]
        done = run_cli("virtual-rig", "--listen", f"udp://127.0.0.1:{port}", "--rig", DEMO_REALTIME)
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == [
        f"bikesim: error: --listen: 'udp://127.0.0.1:{port}': cannot bind: Address already in use"]


def test_rig_without_realtime_is_refused(tmp_path: Path) -> None:
    done = run_cli("run", DEMO_REALTIME, "--rig", "udp://127.0.0.1:9", "--out", tmp_path)
    assert done.returncode == 2
    assert "add --realtime" in done.stderr


def test_a_session_on_the_virtual_rig_resumes_after_a_failsafe_like_a_simulated_one(tmp_path: Path) -> None:
    out = tmp_path / "runs"
    with virtual_rig(tmp_path, "--go-after", "2", "--silent-after", "2.5") as rig:
        failed = run_cli("run", DEMO_REALTIME, "--realtime", "--rig", rig.address, "--out", out)
    assert failed.returncode == 1
    assert "aborted by the failsafe" in failed.stderr and "run the same command again" in failed.stderr
    folder = out / "demo-realtime" / "P01"
    aborted = sorted(folder.rglob("trial-*.mcap"))
    assert [open_trial(p).summary["outcome"] for p in aborted] == ["aborted"]
    with virtual_rig(tmp_path, "--go-after", "2") as rig:
        for _ in range(MACHINE_ATTEMPTS):
            again = run_cli("run", DEMO_REALTIME, "--realtime", "--rig", rig.address, "--out", out)
            # A stall of the shared machine longer than the watchdog is a real failsafe; the
            # operator's answer, running the command again, is what this test is about too.
            if "aborted by the failsafe" not in again.stderr:
                break
    assert again.returncode == 0, again.stderr
    assert "trial 1 link:" in again.stderr and "real time:" in again.stderr
    # As in simulated mode, the aborted trial's file is kept beside the one run again.
    assert open_trial(folder / "trial-001.mcap").summary["outcome"] == "cleared"
    kept = sorted(folder.glob("trial-001.mcap.failed-*"))
    assert kept and all(open_trial(p).summary["outcome"] == "aborted" for p in kept)
    assert not list(folder.rglob("*.partial"))
    assert math.isfinite(rig.stats["round_trip_p99_us"])


@pytest.mark.parametrize(("experiment", "entry", "problem"), [
    ("demo-rig.yaml", "unit: flywheel_drag",
     "rig.pedal.unit: 'flywheel_drag': a flywheel_drag rig makes the speed itself"),
    ("demo-motorcycle.yaml", "model: motorcycle_critical_gap",
     "rider.model: 'motorcycle_critical_gap': a participant's controls drive a bicycle"),
])
def test_what_the_link_cannot_drive_is_refused_before_the_rig_is_called(
        tmp_path: Path, experiment: str, entry: str, problem: str) -> None:
    file = DEMO_REALTIME.parent / experiment
    done = run_cli("run", file, "--realtime", "--rig", "udp://127.0.0.1:9", "--out", tmp_path)
    assert done.returncode == 2
    # The line names the file and the line of the entry, as any other bad input does.
    line = next(number for number, text in enumerate(file.read_text().splitlines(), 1) if entry in text)
    column = file.read_text().splitlines()[line - 1].index(entry) + len(entry.split(": ")[0]) + 3
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(
        f"bikesim: error: {file}:{line}:{column}: {problem}"), done.stderr
    assert not any(tmp_path.iterdir())


def test_a_rehearsal_watchdog_is_the_one_the_failsafe_waits_for_and_each_trial_records_it(
        tmp_path: Path) -> None:
    """``--rehearsal-watchdog-ms`` lengthens the wait for a sensor packet, for a rehearsal on
    a loaded machine, without changing the experiment: the rig goes silent and the failsafe
    fires after the rehearsal's 300 ms, not the experiment's 50 ms."""
    silent_at, rehearsal = 2.5, 0.3  # s
    experiment_watchdog = _loaded().experiment.rig.link.watchdog  # type: ignore[union-attr]
    assert rehearsal > 4 * experiment_watchdog
    for attempt in range(MACHINE_ATTEMPTS):
        out = tmp_path / f"attempt-{attempt}"
        with virtual_rig(tmp_path, "--go-after", "2", "--silent-after", str(silent_at)) as rig:
            done = run_cli("run", DEMO_REALTIME, "--realtime", "--rig", rig.address,
                           "--rehearsal-watchdog-ms", str(rehearsal * 1e3), "--out", out)
        assert done.returncode == 1, done.stderr
        view = open_trial(out / "demo-realtime" / "P01" / "trial-001.mcap")
        if view.summary["duration"] > silent_at - 0.01:
            break  # a stall of the machine longer than 300 ms came first: run it again
    assert "aborted by the failsafe" in done.stderr
    assert (f"watchdog {rehearsal * 1e3:g} ms, a rehearsal's: the experiment's is "
            f"{experiment_watchdog * 1e3:g} ms; not for a participant") in done.stderr
    summary = view.summary
    assert summary["rig_link"]["watchdog"] == rehearsal
    assert summary["rig_link"]["rehearsal_watchdog"] is True
    assert f"(watchdog {rehearsal * 1e3:g} ms)" in summary["reason"]
    # It waited the rehearsal's time from the last packet, far beyond the experiment's.
    failsafe = next(e for e in view.events if e["kind"] == "link_failsafe")
    assert rehearsal <= failsafe["since_last_valid"] <= rehearsal + 0.060
    assert summary["duration"] >= silent_at + rehearsal - LINK_LAG
    # The experiment itself, as the file records it, keeps the participant's watchdog.
    assert view.experiment["rig"]["link"]["watchdog"] == experiment_watchdog


@pytest.mark.parametrize(("args", "problem"), [
    (("--rehearsal-watchdog-ms", "200"),
     "--rehearsal-watchdog-ms: 200.0: goes with --rig: it is the rig link's watchdog"),
    (("--realtime", "--rig", "udp://127.0.0.1:9", "--rehearsal-watchdog-ms", "2"),
     f"--rehearsal-watchdog-ms: 2.0: must be from {2 * LINK_PERIOD * 1e3:g} ms (two packet periods "
     f"at rig.link.rate_hz {round(1 / LINK_PERIOD)}) to 1000 ms"),
    (("--realtime", "--rig", "udp://127.0.0.1:9", "--rehearsal-watchdog-ms", "1500"),
     f"--rehearsal-watchdog-ms: 1500.0: must be from {2 * LINK_PERIOD * 1e3:g} ms"),
])
def test_a_rehearsal_watchdog_without_a_rig_or_out_of_range_is_one_line(
        tmp_path: Path, args: tuple[str, ...], problem: str) -> None:
    done = run_cli("run", DEMO_REALTIME, *args, "--out", tmp_path)
    assert done.returncode == 2, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"bikesim: error: {problem}"), lines
    assert not any(tmp_path.iterdir())
