"""SIGTERM (a lab PC shutting down, a job scheduler, ``timeout``) and SIGHUP (the terminal
closed) stop ``bikesim`` as Ctrl-C does, with real processes, real SUMO and real MCAP files:
the running trial's file is finished as aborted and kept, and a batch's worker processes end
with it."""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
import yaml

from bikesim.record.recover import recover
from bikesim.review import open_trial
from bikesim.session.runner import ORPHAN_GRACE_S
from tests.cli.test_run_resume import session_log, start_paced, wait_for
from tests.conftest import DEMO, ROOT, TWO_LANE_STREET


@pytest.mark.parametrize("stop", [signal.SIGTERM, signal.SIGHUP], ids=["SIGTERM", "SIGHUP"])
def test_a_stopping_signal_mid_trial_finishes_it_as_aborted(tmp_path: Path,
                                                           stop: signal.Signals) -> None:
    """SIGTERM (shut-down, scheduler, `timeout`) and SIGHUP (terminal closed) alike."""
    out, log = tmp_path / "runs", tmp_path / "terminated.log"
    folder = out / "demo" / "P01"
    process = start_paced(DEMO, out, log, pace=1.0)
    try:
        wait_for(lambda: "trial 1/3" in log.read_text()
                 and (folder / "trial-001.mcap.partial").exists(), process, log)
        time.sleep(1.0)  # well inside the trial, which runs for seconds at pace 1
        process.send_signal(stop)
    finally:
        process.wait(timeout=60)
    reason = f"terminated by {stop.name}"
    assert process.returncode == 128 + stop, log.read_text()
    assert f"bikesim: {reason}; finished trial files are kept" in log.read_text()
    assert (f"trial 1 {reason}; its file {folder / 'trial-001.mcap'} is finished "
            "(aborted) and kept") in log.read_text()
    assert sorted(p.name for p in folder.iterdir()) == ["session.jsonl", "trial-001.mcap"]
    trial = open_trial(folder / "trial-001.mcap")  # finished: the reader takes it
    assert (trial.summary["outcome"], trial.summary["reason"]) == ("aborted", reason)
    last = session_log(folder)[-1]
    assert (last["event"], last["trial"], last["outcome"], last["reason"]) == (
        "trial_end", 1, "aborted", reason)


def test_sighup_from_a_closed_terminal_still_finishes_the_trial_and_its_log(tmp_path: Path
                                                                         ) -> None:
    """After SIGHUP the run's terminal is gone (its other end closed, so every write fails):
    what the run would still say must not stop it keeping the trial and its log."""
    out = tmp_path / "runs"
    folder = out / "demo" / "P01"
    controller, terminal = os.openpty()
    os.set_blocking(controller, False)
    process = subprocess.Popen(
        [sys.executable, "-m", "bikesim", "run", str(DEMO), "--out", str(out), "--pace", "1"],
        cwd=ROOT, stdout=terminal, stderr=terminal, start_new_session=True)
    os.close(terminal)
    try:
        deadline = time.monotonic() + 60
        while not (folder / "trial-001.mcap.partial").exists():
            assert process.poll() is None and time.monotonic() < deadline
            with contextlib.suppress(OSError):  # keep the terminal from filling up
                os.read(controller, 65536)
            time.sleep(0.01)
        time.sleep(1.0)
        # The terminal hangs up: SIGHUP, and from then on every write to it fails.
        process.send_signal(signal.SIGHUP)
        os.close(controller)
        process.wait(timeout=60)
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(process.pid, signal.SIGKILL)
    assert process.returncode == 128 + signal.SIGHUP
    assert sorted(p.name for p in folder.iterdir()) == ["session.jsonl", "trial-001.mcap"]
    assert open_trial(folder / "trial-001.mcap").summary["reason"] == "terminated by SIGHUP"
    assert session_log(folder)[-1]["reason"] == "terminated by SIGHUP"


def long_participants(folder: Path) -> Path:
    """The demo's population riding twenty trials, 17 wall seconds or more in all: in each the
    rider waits through 40 gaps too short to take for the one it takes."""
    experiment = yaml.safe_load(DEMO.read_text())
    experiment["name"] = "long"
    experiment["traffic"]["scenario"] = str(TWO_LANE_STREET)
    trial = {"timeout": 120, "lanes": {
        "near": {"lag": 2.0, "gaps": [1.5] * 40 + [8.0], "speed": 11.2},
        "far": {"lag": 4.0, "gaps": [2.0] * 30 + [8.0], "speed": 11.2}}}
    experiment["trials"] = [trial] * 20
    path = folder / "long.yaml"
    path.write_text(yaml.safe_dump(experiment))
    return path


def start_long_batch(tmp_path: Path, out: Path, log: Path, participants: int = 3,
                     workers: int = 2) -> subprocess.Popen[bytes]:
    """A real ``bikesim batch`` of :func:`long_participants` keeping every trial file, in a
    process group of its own; its stderr goes to ``log``, which this process reads back."""
    with open(log, "wb") as stderr:
        return subprocess.Popen(
            [sys.executable, "-m", "bikesim", "batch", str(long_participants(tmp_path)),
             "--participants", str(participants), "--workers", str(workers), "--mcap", "all",
             "--out", str(out)],
            cwd=ROOT, stdout=subprocess.DEVNULL, stderr=stderr, start_new_session=True)


def wait_for_trials(out: Path, count: int, batch: subprocess.Popen[bytes], log: Path) -> None:
    """Until ``count`` trials of the batch in ``out`` are being written."""
    deadline = time.monotonic() + 120
    while len(list((out / "trials").glob("*/*.mcap.partial"))) < count:
        assert batch.poll() is None, log.read_text()
        assert time.monotonic() < deadline
        time.sleep(0.05)


def running_in_group(group: int) -> list[str]:
    """The processes of process group ``group`` that still run, as ``PID command``; a zombie
    (ended, and not yet reaped by init since its parent ended first) does not count."""
    found = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            text = stat.read_text()
            command = (stat.parent / "cmdline").read_bytes().replace(b"\0", b" ").decode()
        except OSError:  # ended meanwhile
            continue
        # The fields after the command's name, which may hold spaces, follow its last ')'.
        state, _, pgrp = text[text.rindex(")") + 2:].split()[:3]
        if int(pgrp) == group and state != "Z":
            found.append(f"{stat.parent.name} {command[:120]}")
    return found


def test_sigterm_to_a_batch_stops_its_workers_and_keeps_their_trial_files(tmp_path: Path) -> None:
    """Only the batch's own process gets the signal (as from `kill PID` or a scheduler): its
    two workers, and the third participant, must not run on, with it or after it."""
    out, log = tmp_path / "batch", tmp_path / "batch.log"
    batch = start_long_batch(tmp_path, out, log)
    trials = out / "trials"
    try:
        wait_for_trials(out, 1, batch, log)
        time.sleep(0.5)  # inside a trial of a wall second or more
        batch.send_signal(signal.SIGTERM)
        signalled = time.monotonic()
        batch.wait(timeout=60)
        ended = time.monotonic()
        while running_in_group(batch.pid) and time.monotonic() < ended + 10:
            time.sleep(0.1)
        assert running_in_group(batch.pid) == [], "processes of the batch outlived it by 10 s"
        # A participant takes 17 s or more: the batch ran none to its end after the signal.
        assert ended - signalled < 10, f"the batch took {ended - signalled:.1f} s to end"
    finally:
        with contextlib.suppress(ProcessLookupError):  # whatever the test leaves running
            os.killpg(batch.pid, signal.SIGKILL)
    errors = log.read_text()
    assert batch.returncode == 143, errors
    assert "bikesim: terminated by SIGTERM; finished trial files are kept" in errors
    assert not (out / "results.parquet").exists()
    assert list(trials.glob("*/*.partial")) == []
    outcomes = {}
    for path in sorted(trials.glob("*/*.mcap")):
        summary = open_trial(path).summary  # finished: the reader takes it
        outcomes[path.relative_to(trials)] = (summary["outcome"], summary["reason"])
    aborted = [name for name, outcome in outcomes.items() if outcome[0] == "aborted"]
    assert aborted, outcomes
    assert all(outcomes[name][1] == "terminated by SIGTERM" for name in aborted), outcomes


def test_a_batch_killed_outright_leaves_no_worker_running_and_every_trial_readable(
        tmp_path: Path) -> None:
    """SIGKILL (the OOM killer, `kill -9`) reaches the batch's own process alone, and no
    handler sees it: its workers must not run on as orphans, and each finishes its file."""
    out, log = tmp_path / "batch", tmp_path / "batch.log"
    batch = start_long_batch(tmp_path, out, log)
    trials = out / "trials"
    try:
        wait_for_trials(out, 2, batch, log)  # both workers are in a trial
        time.sleep(0.5)  # inside the trials, past their set-up
        batch.send_signal(signal.SIGKILL)
        batch.wait(timeout=10)
        ended = time.monotonic()
        # A worker whose stop went astray is ended ORPHAN_GRACE_S after the batch.
        while running_in_group(batch.pid) and time.monotonic() < ended + ORPHAN_GRACE_S + 5:
            time.sleep(0.1)
        assert running_in_group(batch.pid) == [], log.read_text()
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(batch.pid, signal.SIGKILL)
    # Each worker finishes its trial's file as aborted. One whose stop went astray is ended
    # after the grace period: its file is then a .partial, readable up to its last checkpoint.
    for partial in trials.glob("*/*.mcap.partial"):
        assert recover(partial).messages > 0, log.read_text()
    finished = [open_trial(path).summary for path in sorted(trials.glob("*/*.mcap"))]
    assert len(finished) == 2, log.read_text()
    assert all(s["outcome"] == "aborted" for s in finished)


def test_a_stop_that_lands_inside_a_c_callback_is_taken_once_it_returns() -> None:
    """numba, loading a kernel, runs Python code called back from C (llvmlite through
    ctypes); ctypes prints and drops an exception raised there. A SIGTERM landing then must
    still stop the process, and be reported once, not as an ignored exception."""
    script = textwrap.dedent("""
        import ctypes, os, signal, time
        from bikesim.session.runner import Terminated, stop_once
        signal.signal(signal.SIGTERM, stop_once)

        def inside_c():
            os.kill(os.getpid(), signal.SIGTERM)
            deadline = time.monotonic() + 0.2
            while time.monotonic() < deadline:  # the handler runs here, between bytecodes
                pass

        ctypes.CFUNCTYPE(None)(inside_c)()
        try:
            time.sleep(5)
            print("not stopped")
        except Terminated as stop:
            print(stop)
        """)
    done = subprocess.run([sys.executable, "-c", script], cwd=ROOT, capture_output=True,
                          text=True, timeout=30)
    assert (done.stdout, done.stderr) == ("terminated by SIGTERM\n", "")
