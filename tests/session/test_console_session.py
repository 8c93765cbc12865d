"""The operator's console driving a real session: ``bikesim run --realtime`` on the virtual
rig with ``--console``, the console in headless Chromium.

The protocol's start rule is ``operator_go``: the first trial's traffic waits for the Go the
test presses on the console, and the second trial is aborted from the console while it
waits. A note typed in between lands in ``session.jsonl``. Everything runs in real time."""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import orjson
import pytest
from playwright.sync_api import TimeoutError as PlaywrightTimeoutError

from bikesim.protocol.load import load_experiment
from bikesim.review.trial import open_trial
from tests.display.browser import BrowserPage, chromium, open_page
from tests.display.live_run import live_run
from tests.hil.virtual import virtual_rig
from tests.session.protocols import protocol_experiment

__all__ = ["chromium", "open_page"]  # the fixtures

SUMO_STEP = 0.01  # s, the demo's traffic.step_length
TICK = 0.001  # s, its timestep
# A rider who waits at the kerb for 6 s of each trial, then rides across: the virtual rig
# restarts the script at each trial's first command.
WAITING_SCRIPT = """time,pedal_torque,front_brake,rear_brake,handlebar_angle
0.0,0,0,0,0
6.0,0,0,0,0
6.001,30,0,0,0
"""
GO_AFTER = 1.5  # s after the console shows the trial running
# The longest rehearsal watchdog a run accepts: the test is of the console, and on a loaded
# machine a shorter one can end trial 1 safe before the second trial is reached.
REHEARSAL_WATCHDOG_MS = "1000"
NOTE = "P01 said she was ready; helmet checked"
STATE = "window.bikesimConsole.state()"


def _session_log(folder: Path) -> list[dict[str, Any]]:
    return [orjson.loads(line) for line in (folder / "session.jsonl").read_text().splitlines()]


def _wait_for_trial_running(page: BrowserPage, trial: int) -> None:
    page.page.wait_for_function(
        f"{STATE}.session !== null && {STATE}.session.trials[{trial - 1}].state === 'running'"
        f" && {STATE}.status !== null && {STATE}.status.trial === {trial}", timeout=120_000)


def _how_trial_1_ended(tmp_path: Path) -> str:
    files = list(tmp_path.glob("runs/*/P01/trial-001.mcap"))
    if not files:
        return "no file"
    summary = open_trial(files[0]).summary
    return f"{summary.get('outcome')} ({summary.get('reason')})"


def test_the_console_starts_notes_and_aborts_a_real_time_session_on_the_virtual_rig(
        tmp_path: Path, open_page: Callable[..., BrowserPage]) -> None:
    experiment = protocol_experiment(tmp_path, {
        "start": "operator_go", "blocks": [{"name": "main", "repetitions": 2}]})
    script = tmp_path / "waiting.csv"
    script.write_text(WAITING_SCRIPT)
    with virtual_rig(tmp_path, "--rider", str(script)) as rig, \
            live_run(experiment, tmp_path / "runs", "--realtime", "--rig", rig.address,
                     "--rehearsal-watchdog-ms", REHEARSAL_WATCHDOG_MS, serve="--console") as run:
        page = open_page(run.url, {"width": 1280, "height": 720})
        page.page.wait_for_function(f"{STATE}.role === 'driver'", timeout=60_000)
        _wait_for_trial_running(page, 1)
        time.sleep(GO_AFTER)
        page.page.click('button[data-command="go"]')
        page.page.fill("#note-text", NOTE)
        page.page.keyboard.press("Enter")
        try:
            _wait_for_trial_running(page, 2)
        except PlaywrightTimeoutError:
            pytest.fail(f"trial 2 never ran; trial 1 ended: {_how_trial_1_ended(tmp_path)}; "
                        f"stderr: {''.join(run.stderr)}")
        time.sleep(GO_AFTER)
        page.page.click('button[data-command="abort_trial"]')
        page.page.wait_for_function(f"{STATE}.session.trials[1].state === 'done'",
                                    timeout=60_000)
        assert page.errors == []
        # The session stops after an aborted trial, as after any: exit 1, its file kept.
        assert run.wait(timeout=60) == 1, "".join(run.stderr)
    commands = rig.commands  # read back once the rig has stopped
    [folder] = tmp_path.glob("runs/*/P01")

    # Trial 1: no traffic before the Go; then it starts at the first SUMO step after it (the
    # loop reads the console's commands at every SUMO step while a trial runs).
    first = open_trial(folder / "trial-001.mcap")
    start = first.summary["start"]
    assert start["rule"] == "operator_go" and start["met"] == "operator's Go"
    # The Go is the press as the console's server stamped it, on the trial's clock.
    go_at = start["go_monotonic_s"] - start["tick0_monotonic_s"]
    assert go_at > GO_AFTER, "the Go came before the console showed the trial running"
    [traffic_start] = [e["t"] for e in first.events if e["kind"] == "traffic_start"]
    late = first.summary["realtime"]["lateness_max"]
    assert 0.0 <= traffic_start - go_at <= SUMO_STEP + TICK + late, (traffic_start - go_at, late)
    assert first.table("/traffic/vehicles")["t"].min() == pytest.approx(traffic_start)
    assert first.summary["outcome"] != "aborted"

    # The note, with the time it was given, between the two trials' starts.
    log = _session_log(folder)
    [note] = [r for r in log if r["event"] == "note"]
    assert note["text"] == NOTE
    starts = [r["wall_time"] for r in log if r["event"] == "trial_start"]
    assert starts[0] < note["given_at"] < starts[1], (note, starts)  # ISO 8601, both UTC

    # Trial 2: aborted from the console while it waited, its file finished and readable.
    second = open_trial(folder / "trial-002.mcap")
    assert second.summary["outcome"] == "aborted"
    assert second.summary["reason"] == "OperatorAbort: aborted by the operator"
    assert second.summary["start"]["met"] == "not met"
    assert not [e for e in second.events if e["kind"] == "traffic_start"]
    # The platform brought home and the rig told so, as after the watchdog: the last
    # command carries the failsafe flag, and the platform's setpoints before it are home.
    assert commands[-1]["flags"] == 1
    homing = [c for c in commands[:-1] if not c["flags"]][-1]
    platform = load_experiment(experiment).experiment.platform
    assert platform is not None
    actuators = len(platform.to_config().actuator_limits())
    assert homing["platform_setpoints"][:actuators] == [0.0] * actuators
    assert homing["pedal_brake_torque"] == homing["pedal_motor_torque"] == 0.0
    assert homing["handlebar_torque"] == 0.0
