"""``bikesim run`` resumes a participant's session after SIGKILL or Ctrl-C, with real
processes, real SUMO and real MCAP files: every planned trial ends up completed exactly
once, the trial that was cut short is kept as ``.failed-N``, and the session log says
what happened. A changed experiment is refused unless ``--new-session`` is given."""

from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import orjson
import pytest

from bikesim.record.mcap import read_trial
from bikesim.record.recover import recover
from tests.conftest import ROOT, CliResult, ctrl_c_interrupts, run_cli

PACE = 4.0  # simulated seconds per wall-clock second while a run is to be cut short
TRIALS = 3
SHORT = f"""
name: short
seed: 7
traffic: {{scenario: "{ROOT / 'traffic' / 'one-lane'}"}}
rider: {{critical_gap: 3.0, pedal_torque: 40.0}}
participants: [P01, P02]
trials:
  - timeout: 10
    lanes:
      near_1: {{lag: 1.0, gaps: [1.5, 4.0], speed: 8.0}}
  - timeout: 10
    lanes:
      near_1: {{lag: 2.0, gaps: [5.0], speed: 8.0}}
  - timeout: 10
    lanes:
      near_1: {{lag: 1.5, gaps: [2.0, 4.5], speed: 8.0}}
"""


def short_experiment(folder: Path, text: str = SHORT, name: str = "short.yaml") -> Path:
    """Three trials of 6 to 8 simulated seconds on a one-lane street."""
    path = folder / name
    path.write_text(text)
    return path


@pytest.fixture(scope="module")
def reference(tmp_path_factory: pytest.TempPathFactory) -> dict[int, dict[str, Any]]:
    """Each trial's summary from one uninterrupted run (trials are deterministic)."""
    folder = tmp_path_factory.mktemp("reference")
    done = run_cli("run", short_experiment(folder), "--out", folder / "runs")
    assert done.returncode == 0, done.stderr
    summaries = {index: read_trial(folder / "runs" / "short" / "P01" / f"trial-{index:03d}.mcap")
                 .topic("/trial/summary")[0][1] for index in range(1, TRIALS + 1)}
    assert all(s["outcome"] == "cleared" for s in summaries.values())
    return summaries


def start_paced(experiment: Path, out: Path, log: Path, pace: float = PACE
                ) -> subprocess.Popen[bytes]:
    """A real ``bikesim run`` at ``pace``; SIGINT acts as Ctrl-C even when the test runner
    was started with it ignored (as background jobs are)."""
    return subprocess.Popen(
        [sys.executable, "-m", "bikesim", "run", str(experiment), "--out", str(out),
         "--pace", str(pace)], cwd=ROOT, stdout=subprocess.DEVNULL, stderr=open(log, "wb"),
        preexec_fn=ctrl_c_interrupts)


def wait_for(condition: Callable[[], bool], process: subprocess.Popen[bytes], log: Path) -> None:
    deadline = time.monotonic() + 60
    while not condition():
        assert process.poll() is None, log.read_text()
        assert time.monotonic() < deadline
        time.sleep(0.005)


def interrupt_in_trial(experiment: Path, out: Path, trial: int, delay: float, sig: signal.Signals,
                       log: Path) -> int:
    """Start a paced run, send ``sig`` ``delay`` wall seconds after this run's file of trial
    ``trial`` appeared, and return the exit code."""
    partial = out / "short" / "P01" / f"trial-{trial:03d}.mcap.partial"
    process = start_paced(experiment, out, log)
    try:
        # The progress line comes after an earlier run's partial was renamed away and before
        # this run's partial is created.
        wait_for(lambda: f"trial {trial}/{TRIALS}" in log.read_text() and partial.exists(),
                 process, log)
        time.sleep(delay)
        os.kill(process.pid, sig)
    finally:
        process.wait(timeout=60)
    return process.returncode


def session_log(folder: Path) -> list[dict[str, Any]]:
    """Every line of the session log, each of which must be a JSON object."""
    lines = (folder / "session.jsonl").read_bytes().split(b"\n")
    assert lines[-1] == b""  # every record ends its line
    records = [orjson.loads(line) for line in lines[:-1]]
    assert all(isinstance(r, dict) and "event" in r and "wall_time" in r for r in records)
    return records


def check_every_trial_once(folder: Path, reference: dict[int, dict[str, Any]],
                           failed: dict[int, list[str]]) -> list[dict[str, Any]]:
    """One finished file per planned trial, each the same trial as in the uninterrupted run;
    exactly the ``failed`` copies besides; a log whose every attempt has a start and an end
    (or a recorded failure). Returns the log."""
    names = sorted(p.name for p in folder.iterdir())
    kept = sorted(name for names_ in failed.values() for name in names_)
    assert names == sorted(["session.jsonl", *(f"trial-{i:03d}.mcap" for i in range(1, TRIALS + 1)),
                            *kept])
    indices = []
    for index in range(1, TRIALS + 1):
        trial = read_trial(folder / f"trial-{index:03d}.mcap")
        indices.append(int(trial.metadata["trial"]["trial_index"]))
        summary = trial.topic("/trial/summary")[0][1]
        assert summary == reference[index]
    assert indices == list(range(1, TRIALS + 1))

    records = session_log(folder)
    assert records[0]["event"] == "session_start"
    assert [r["event"] for r in records].count("session_start") == 1
    ends = [r for r in records if r["event"] == "trial_end" and r["outcome"] != "aborted"]
    assert sorted(r["trial"] for r in ends) == list(range(1, TRIALS + 1))  # each done once
    for index in range(1, TRIALS + 1):
        mine = [r for r in records if r.get("trial") == index]
        # Every start is closed: by the trial's end, or by the failure the next run found.
        for record, after in zip(mine, [*mine[1:], None], strict=True):
            if record["event"] == "trial_start":
                assert after is not None and after["event"] in {"trial_end", "trial_failed"}
        failures = [r for r in mine if r["event"] == "trial_failed"]
        assert [name for r in failures for name in r["kept"]] == failed.get(index, [])
        assert [r["event"] for r in mine].count("trial_start") == 1 + len(failures)
    return records


def check_kept_partial(path: Path, trial: int, tmp_path: Path) -> float:
    """A kept partial file is a real MCAP of that trial, recoverable; returns the simulated
    time it reached [s]."""
    assert path.read_bytes()[:8] == b"\x89MCAP0\r\n"
    done = recover(path, tmp_path / f"recovered-{path.name}.mcap")
    assert read_trial(done.path).metadata["trial"]["trial_index"] == str(trial)
    return done.last_time


# Kill points: the trial to cut short and how far into it, drawn once with a fixed seed
# so the test is repeatable but the moments are not hand-picked. One per trial.
_rng = random.Random(20041243)
KILLS = [(trial, round(_rng.uniform(0.15, 0.85), 3)) for trial in (1, 2, 3)]


@pytest.mark.parametrize(("trial", "fraction"), KILLS)
def test_sigkill_mid_trial_then_run_again_completes_every_trial_exactly_once(
        tmp_path: Path, reference: dict[int, dict[str, Any]], trial: int, fraction: float) -> None:
    experiment, out = short_experiment(tmp_path), tmp_path / "runs"
    folder = out / "short" / "P01"
    paced = reference[trial]["duration"] / PACE  # wall seconds the paced loop takes
    code = interrupt_in_trial(experiment, out, trial, fraction * paced, signal.SIGKILL,
                              tmp_path / "killed.log")
    assert code == -signal.SIGKILL
    name = f"trial-{trial:03d}.mcap"
    assert (folder / f"{name}.partial").exists() and not (folder / name).exists()  # mid-trial

    again = run_cli("run", experiment, "--out", out)
    assert again.returncode == 0, again.stderr
    lines = again.stdout.splitlines()
    assert lines[0] == (f"resuming session 1 of P01 in {folder}: {trial - 1} of {TRIALS} trials "
                        f"done, {TRIALS - trial + 1} to run")
    for earlier in range(1, trial):
        assert f"trial {earlier}: already done (cleared), trial-{earlier:03d}.mcap" in lines
    assert (f"trial {trial}: in flight when the previous run stopped; kept as "
            f"{name}.partial.failed-1; running it again") in lines
    assert again.stderr.count("trial ") == TRIALS - trial + 1  # only the unfinished ones ran
    records = check_every_trial_once(folder, reference, {trial: [f"{name}.partial.failed-1"]})
    assert records[-1 - 2 * (TRIALS - trial + 1) - 1]["event"] == "session_resume"
    reached = check_kept_partial(folder / f"{name}.partial.failed-1", trial, tmp_path)
    assert reached < reference[trial]["duration"]


def test_killed_twice_in_the_same_trial_keeps_both_partials_numbered_in_turn(
        tmp_path: Path, reference: dict[int, dict[str, Any]]) -> None:
    experiment, out = short_experiment(tmp_path), tmp_path / "runs"
    folder = out / "short" / "P01"
    rng = random.Random(7)
    paced = reference[2]["duration"] / PACE
    for attempt in (1, 2):
        code = interrupt_in_trial(experiment, out, 2, rng.uniform(0.2, 0.8) * paced,
                                  signal.SIGKILL, tmp_path / f"killed-{attempt}.log")
        assert code == -signal.SIGKILL
    again = run_cli("run", experiment, "--out", out)
    assert again.returncode == 0, again.stderr
    assert ("trial 2: in flight when the previous run stopped; kept as "
            "trial-002.mcap.partial.failed-2; running it again") in again.stdout.splitlines()
    check_every_trial_once(folder, reference, {2: ["trial-002.mcap.partial.failed-1",
                                                   "trial-002.mcap.partial.failed-2"]})
    first = (folder / "trial-002.mcap.partial.failed-1").read_bytes()
    assert first != (folder / "trial-002.mcap.partial.failed-2").read_bytes()


def test_ctrl_c_mid_trial_finishes_it_as_aborted_and_run_again_redoes_it(
        tmp_path: Path, reference: dict[int, dict[str, Any]]) -> None:
    """An interrupted trial does not count as done: the participant did not finish it. Its
    finished, aborted file is kept as trial-NNN.mcap.failed-N and the trial is run again."""
    experiment, out = short_experiment(tmp_path), tmp_path / "runs"
    folder = out / "short" / "P01"
    delay = random.Random(3).uniform(0.2, 0.8) * reference[2]["duration"] / PACE
    log = tmp_path / "interrupted.log"
    code = interrupt_in_trial(experiment, out, 2, delay, signal.SIGINT, log)
    assert code == 130, log.read_text()
    assert "trial 2 interrupted" in log.read_text()
    assert sorted(p.name for p in folder.iterdir()) == [
        "session.jsonl", "trial-001.mcap", "trial-002.mcap"]
    aborted = read_trial(folder / "trial-002.mcap").topic("/trial/summary")[0][1]
    assert aborted["outcome"] == "aborted" and aborted["reason"] == "interrupted by the operator"
    last = session_log(folder)[-1]
    assert (last["event"], last["trial"], last["outcome"]) == ("trial_end", 2, "aborted")

    again = run_cli("run", experiment, "--out", out)
    assert again.returncode == 0, again.stderr
    assert ("trial 2: aborted (interrupted by the operator); kept as trial-002.mcap.failed-1; "
            "running it again") in again.stdout.splitlines()
    check_every_trial_once(folder, reference, {2: ["trial-002.mcap.failed-1"]})
    kept = read_trial(folder / "trial-002.mcap.failed-1")  # finished: the reader takes it
    assert kept.topic("/trial/summary")[0][1] == aborted
    assert kept.metadata["trial"]["trial_index"] == "2"


def snapshot(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*"))
            if p.is_file()}


def one_error_line(result: CliResult) -> str:
    assert result.returncode == 2, result.stderr
    assert result.stdout == ""
    lines = result.stderr.splitlines()
    assert len(lines) == 1
    return lines[0]


def test_a_changed_experiment_is_refused_unless_a_new_session_is_asked_for(
        tmp_path: Path, reference: dict[int, dict[str, Any]]) -> None:
    experiment, out = short_experiment(tmp_path), tmp_path / "runs"
    root = out / "short" / "P01"
    assert run_cli("run", experiment, "--out", out).returncode == 0
    before = snapshot(root)
    old_sha = session_log(root)[0]["protocol_sha256"]

    changed = short_experiment(tmp_path, SHORT.replace("gaps: [5.0]", "gaps: [5.5]"), "gap.yaml")
    line = one_error_line(run_cli("run", changed, "--out", out))
    new_sha = line.split(f"({old_sha[:12]} → ")[1][:12]
    assert line == (f"bikesim: error: {root}: the plan changed since session 1 of P01 began: the "
                    "conditions of trial 2 differ (near_1.gaps[0] 5.0 → 5.5); the resolved "
                    f"experiment's sha256 changed ({old_sha[:12]} → {new_sha}); bikesim does not mix "
                    "two plans in one session: pass --new-session to start session 2 in "
                    f"{root / 'session-2'}, or another --out")
    assert snapshot(root) == before

    rider = short_experiment(tmp_path, SHORT.replace("critical_gap: 3.0", "critical_gap: 3.2"),
                             "rider.yaml")
    line = one_error_line(run_cli("run", rider, "--out", out))
    assert "resolved experiment's sha256 changed" in line and "at rider.critical_gap 3.0 → 3.2" in line
    assert "conditions" not in line
    assert snapshot(root) == before

    fresh = run_cli("run", changed, "--out", out, "--new-session")
    assert fresh.returncode == 0, fresh.stderr
    session = root / "session-2"
    assert fresh.stdout.splitlines()[0] == (f"new session 2 of P01 in {session}; the files of "
                                            "session 1 are left as they are")
    assert {k: v for k, v in snapshot(root).items() if not k.startswith("session-2/")} == before
    assert sorted(p.name for p in session.iterdir()) == [
        "session.jsonl", "trial-001.mcap", "trial-002.mcap", "trial-003.mcap"]
    conditions = orjson.loads(read_trial(session / "trial-002.mcap").metadata["trial"]["conditions"])
    assert conditions["near_1"]["gaps"] == [5.5]
    records = session_log(session)
    assert records[0]["event"] == "session_start" and records[0]["session"] == 2
    assert records[0]["plan_sha256"] != session_log(root)[0]["plan_sha256"]
    assert [r["event"] for r in records[1:]] == ["trial_start", "trial_end"] * TRIALS

    # The new session is now the current one: the changed file resumes it (all done) ...
    done = run_cli("run", changed, "--out", out)
    assert done.returncode == 0, done.stderr
    assert done.stdout == f"all {TRIALS} trials of P01 are done (session 2, {session}); nothing to run\n"
    # ... and the original file is refused, naming session 2.
    line = one_error_line(run_cli("run", experiment, "--out", out))
    assert "since session 2 of P01 began: the conditions of trial 2 differ (near_1.gaps[0] 5.5 → 5.0)" \
        in line and f"start session 3 in {root / 'session-3'}" in line


def test_when_every_trial_is_done_nothing_is_run_or_written(
        tmp_path: Path, reference: dict[int, dict[str, Any]]) -> None:
    experiment, out = short_experiment(tmp_path), tmp_path / "runs"
    folder = out / "short" / "P01"
    assert run_cli("run", experiment, "--out", out).returncode == 0
    before = {p.name: (p.read_bytes(), p.stat().st_mtime_ns) for p in folder.iterdir()}
    again = run_cli("run", experiment, "--out", out)
    assert again.returncode == 0, again.stderr
    assert again.stdout == f"all {TRIALS} trials of P01 are done (session 1, {folder}); nothing to run\n"
    assert again.stderr == ""
    assert {p.name: (p.read_bytes(), p.stat().st_mtime_ns) for p in folder.iterdir()} == before
    check_every_trial_once(folder, reference, {})


def test_a_trial_finished_but_not_logged_is_adopted_not_run_twice(
        tmp_path: Path, reference: dict[int, dict[str, Any]]) -> None:
    """A kill between the file's final rename and the log's trial_end leaves a complete
    trial: the participant has ridden it, so it counts."""
    experiment, out = short_experiment(tmp_path), tmp_path / "runs"
    folder = out / "short" / "P01"
    assert run_cli("run", experiment, "--out", out).returncode == 0
    log = folder / "session.jsonl"
    lines = log.read_bytes().splitlines(keepends=True)
    assert orjson.loads(lines[-1])["event"] == "trial_end"
    log.write_bytes(b"".join(lines[:-1]))
    again = run_cli("run", experiment, "--out", out)
    assert again.returncode == 0, again.stderr
    assert again.stdout.splitlines() == [
        f"all {TRIALS} trials of P01 are done (session 1, {folder}); nothing to run",
        "trial 3: already done (cleared), trial-003.mcap; the run stopped before logging its end, "
        "which is logged now"]
    records = check_every_trial_once(folder, reference, {})
    assert records[-1]["event"] == "trial_end" and records[-1]["logged_after_restart"] is True

    # A finished trial whose file has gone is not silently ridden again.
    os.rename(folder / "trial-002.mcap", tmp_path / "elsewhere.mcap")
    line = one_error_line(run_cli("run", experiment, "--out", out))
    assert line == (f"bikesim: error: {folder / 'trial-002.mcap'}: is missing, but session.jsonl "
                    "records trial 2 as finished (cleared); put the file back, or pass --new-session "
                    "to start a new session")


def test_a_second_run_of_the_same_participant_at_the_same_time_is_refused(tmp_path: Path) -> None:
    experiment, out = short_experiment(tmp_path), tmp_path / "runs"
    folder = out / "short" / "P01"
    log = tmp_path / "first.log"
    # A quarter of real time (trial 1 alone takes about half a minute), so that the first run
    # still holds the lock when the second has started up on a loaded machine; it is killed
    # once the second is refused.
    process = start_paced(experiment, out, log, pace=0.25)
    try:
        wait_for((folder / "trial-001.mcap.partial").exists, process, log)
        line = one_error_line(run_cli("run", experiment, "--out", out))
        assert line == (f"bikesim: error: {folder}: another bikesim run is running this "
                        "participant's trials; wait for it to end")
        assert [r["event"] for r in session_log(folder)][:2] == ["session_start", "trial_start"]
        assert "session_resume" not in (folder / "session.jsonl").read_text()
    finally:
        process.kill()
        process.wait(timeout=60)


def test_a_trial_aborted_by_an_exception_stops_the_run_and_is_run_again_next_time(
        tmp_path: Path, reference: dict[int, dict[str, Any]],
        monkeypatch: pytest.MonkeyPatch) -> None:
    """Today's guarantee stays: the aborted trial's file is finished and the run stops with
    exit code 1. Run again, the trial is run again and its aborted file kept."""
    from bikesim.cli.run import TerminalReport
    from bikesim.errors import BikesimError, InputError
    from bikesim.session.runner import SessionRequest, run_session
    from bikesim.traffic.detection import CrossingDetector

    made: list[CrossingDetector] = []
    init, step = CrossingDetector.__init__, CrossingDetector.step

    def counting_init(self: CrossingDetector, *args: Any, **kwargs: Any) -> None:
        made.append(self)
        init(self, *args, **kwargs)

    def failing_step(self: CrossingDetector, tick: int) -> None:
        if len(made) == 2 and self is made[1] and tick >= 2000:  # 2 s into trial 2
            raise RuntimeError("detector failed")
        step(self, tick)

    monkeypatch.setattr(CrossingDetector, "__init__", counting_init)
    monkeypatch.setattr(CrossingDetector, "step", failing_step)
    experiment, out = short_experiment(tmp_path), tmp_path / "runs"
    folder = out / "short" / "P01"
    with pytest.raises(BikesimError, match="trial 2 aborted") as failed:
        run_session(SessionRequest(experiment, out=out), TerminalReport())
    assert not isinstance(failed.value, InputError) and failed.value.exit_code == 1
    assert sorted(p.name for p in folder.iterdir()) == [
        "session.jsonl", "trial-001.mcap", "trial-002.mcap"]
    aborted = read_trial(folder / "trial-002.mcap").topic("/trial/summary")[0][1]
    assert aborted["outcome"] == "aborted" and aborted["reason"] == "RuntimeError: detector failed"
    monkeypatch.undo()

    again = run_cli("run", experiment, "--out", out)
    assert again.returncode == 0, again.stderr
    assert ("trial 2: aborted (RuntimeError: detector failed); kept as trial-002.mcap.failed-1; "
            "running it again") in again.stdout.splitlines()
    check_every_trial_once(folder, reference, {2: ["trial-002.mcap.failed-1"]})


KILL_BEFORE_RENAME = """
import os, signal, sys, threading
import bikesim.record.mcap as mcap
from bikesim.cli.app import main

fsync, doomed = mcap._fsync_path, os.environ["KILL_BEFORE_RENAMING"]


def fsync_then_die(path):
    # The writer's own fsync. The one of the doomed file on the loop's thread is its last:
    # the file has its last byte, and the rename comes next.
    fsync(path)
    if path.name == doomed and threading.current_thread() is threading.main_thread():
        os.kill(os.getpid(), signal.SIGKILL)


mcap._fsync_path = fsync_then_die
sys.argv = ["bikesim", *sys.argv[1:]]
main()
"""


def test_a_kill_after_the_last_byte_and_before_the_rename_does_not_ride_the_trial_again(
        tmp_path: Path, reference: dict[int, dict[str, Any]]) -> None:
    experiment, out = short_experiment(tmp_path), tmp_path / "runs"
    folder = out / "short" / "P01"
    killed = subprocess.run(
        [sys.executable, "-c", KILL_BEFORE_RENAME, "run", str(experiment), "--out", str(out)],
        cwd=ROOT, capture_output=True, text=True, timeout=300, check=False,
        env=dict(os.environ, KILL_BEFORE_RENAMING="trial-002.mcap.partial"))
    assert killed.returncode == -signal.SIGKILL, killed.stderr
    # The state the kill leaves: trial 2 complete under its working name, its end not logged.
    assert sorted(p.name for p in folder.iterdir()) == [
        "session.jsonl", "trial-001.mcap", "trial-002.mcap.partial"]
    assert [(r["event"], r.get("trial")) for r in session_log(folder)][-2:] == [
        ("trial_end", 1), ("trial_start", 2)]
    complete = (folder / "trial-002.mcap.partial").read_bytes()
    assert complete[-8:] == b"\x89MCAP0\r\n"
    assert read_trial(folder / "trial-002.mcap.partial").topic("/trial/summary")[0][1] == reference[2]

    # `recover` copies it unchanged, with the outcome it recorded.
    copy = tmp_path / "recovered.mcap"
    recovered = run_cli("recover", folder / "trial-002.mcap.partial", "--out", copy)
    assert recovered.returncode == 0, recovered.stderr
    assert copy.read_bytes() == complete
    assert read_trial(copy).metadata["trial"]["outcome"] == reference[2]["outcome"] == "cleared"
    assert recovered.stdout.startswith(f"{copy}: complete (the writer finished it; the run stopped "
                                       "before renaming it): copied unchanged, ")
    assert recovered.stdout.endswith(", outcome cleared as recorded\n")

    again = run_cli("run", experiment, "--out", out)
    assert again.returncode == 0, again.stderr
    assert again.stdout.splitlines()[:4] == [
        f"resuming session 1 of P01 in {folder}: 2 of {TRIALS} trials done, 1 to run",
        "trial 1: already done (cleared), trial-001.mcap",
        "trial 2: already done (cleared), trial-002.mcap; the run stopped after the file's last "
        "byte, before renaming it from trial-002.mcap.partial: it is renamed and its end logged "
        "now",
        "trial 3: to run"]
    assert "trial 2/" not in again.stderr and again.stderr.count("trial 3/") == 1  # 3 rode, not 2
    assert (folder / "trial-002.mcap").read_bytes() == complete
    records = check_every_trial_once(folder, reference, {})  # trial 2 started once, ended once
    end = next(r for r in records if r["event"] == "trial_end" and r["trial"] == 2)
    assert end["logged_after_restart"] is True and end["renamed_from"] == "trial-002.mcap.partial"
    assert (end["outcome"], end["reason"]) == (reference[2]["outcome"], reference[2]["reason"])


def test_a_partial_cut_off_after_its_summary_counts_as_done_once_recovered(
        tmp_path: Path, reference: dict[int, dict[str, Any]]) -> None:
    """Cut off while its index was written (after the summary and the outcome): `run` alone
    would run it again, since the writer did not finish the file; `recover` keeps its recorded
    outcome, and `run` then counts it as done."""
    from mcap.stream_reader import StreamReader

    experiment, out = short_experiment(tmp_path), tmp_path / "runs"
    folder = out / "short" / "P01"
    assert run_cli("run", experiment, "--out", out).returncode == 0
    final, partial = folder / "trial-003.mcap", folder / "trial-003.mcap.partial"
    complete = final.read_bytes()
    with open(final, "rb") as stream:  # where the data ends, by the official reader
        data_end = next(stream.tell() for record in StreamReader(stream).records
                        if type(record).__name__ == "DataEnd")
    final.unlink()
    cut = complete[:(data_end + len(complete)) // 2]
    partial.write_bytes(cut)
    log = folder / "session.jsonl"
    lines = log.read_bytes().splitlines(keepends=True)
    assert orjson.loads(lines[-1])["event"] == "trial_end"
    log.write_bytes(b"".join(lines[:-1]))

    recovered = run_cli("recover", partial)
    assert recovered.returncode == 0, recovered.stderr
    assert "outcome cleared as recorded" in recovered.stdout and "no message is lost" in recovered.stdout
    again = run_cli("run", experiment, "--out", out)
    assert again.returncode == 0, again.stderr
    assert again.stdout.splitlines() == [
        f"all {TRIALS} trials of P01 are done (session 1, {folder}); nothing to run",
        "trial 3: already done (cleared), trial-003.mcap; the run stopped before logging its end, "
        "which is logged now; a stray file is kept as trial-003.mcap.partial.failed-1"]
    assert again.stderr == ""  # nothing rode
    (tmp_path / "complete.mcap").write_bytes(complete)
    assert read_trial(final).messages == read_trial(tmp_path / "complete.mcap").messages
    assert read_trial(final).topic("/trial/summary")[0][1] == reference[3]
    assert (folder / "trial-003.mcap.partial.failed-1").read_bytes() == cut
    assert [r["event"] for r in session_log(folder) if r.get("trial") == 3] == [
        "trial_start", "trial_end"]
