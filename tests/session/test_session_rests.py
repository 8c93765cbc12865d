"""Between a session's trials: the inter-trial interval and a break, measured from
``session.jsonl``, and an adaptive practice block that ends at its criterion, the same
after a resume as without."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from datetime import datetime
from pathlib import Path
from typing import Any

import pytest

from bikesim.record.session import read_session_log
from tests.conftest import run_cli
from tests.session.protocols import protocol_experiment

INTERVAL = 3.0  # s, the protocol's inter_trial_interval
BREAK = 2.0  # s, its break after the first block
TOLERANCE = 0.020  # s, how far the rest may be from the interval


def _records(folder: Path) -> list[dict[str, Any]]:
    return list(read_session_log(folder / "session.jsonl").records)


def _at(record: dict[str, Any]) -> datetime:
    return datetime.fromisoformat(record["wall_time"])


def _rest_between(records: list[dict[str, Any]], before: int, after: int) -> float:
    """Wall-clock seconds from trial ``before``'s end to trial ``after``'s start."""
    end = next(r for r in records if r["event"] == "trial_end" and r["trial"] == before)
    start = next(r for r in records if r["event"] == "trial_start" and r["trial"] == after)
    return (_at(start) - _at(end)).total_seconds()


def test_the_inter_trial_interval_and_a_break_are_kept_in_real_time(tmp_path: Path) -> None:
    experiment = protocol_experiment(tmp_path, {
        "start": {"rule": "stopped_at_kerb", "settle": 0.0},
        "inter_trial_interval": INTERVAL,
        "blocks": [{"name": "first", "repetitions": 2}, {"name": "second"}],
        "breaks": [{"after_block": "first", "seconds": BREAK, "message": "Have a rest"}]})
    result = run_cli("run", experiment, "--realtime", "--out", tmp_path / "runs", timeout=600)
    assert result.returncode == 0, result.stderr
    records = _records(tmp_path / "runs" / "demo-realtime" / "P01")
    assert [r["outcome"] for r in records if r["event"] == "trial_end"] == ["cleared"] * 3
    interval = _rest_between(records, 1, 2)
    rest = _rest_between(records, 2, 3)
    assert interval == pytest.approx(INTERVAL, abs=TOLERANCE), interval
    # Between blocks the break takes the place of the interval.
    assert rest == pytest.approx(BREAK, abs=TOLERANCE), rest
    kinds = [(r["event"], r.get("kind")) for r in records if r["event"].startswith("rest_")]
    assert kinds == [("rest_start", "interval"), ("rest_start", "break")]


# A practice block of one stream run under two timeouts: in 3 s the synthetic rider (it
# waits out a 2.5 s lag shorter than its 3.5 s critical gap) cannot cross, in 30 or 31 s it
# can.
CRITERION = {
    "stream": {"timeout": {"factor": "limit"},
               "lanes": {"near": {"lag": 2.5, "speed": 11.2}, "far": {"lag": 2.5, "speed": 11.2}}},
    "blocks": [
        {"name": "practice", "kind": "practice",
         "conditions": [{"limit": 3.0}, {"limit": 30.0}, {"limit": 31.0}],
         "until": {"cleared_in_a_row": 2, "max_trials": 6}},
        {"name": "main", "conditions": [{"limit": 30.0}]}],
}
# In the block's fixed order its trials are timeout, cleared, cleared (met at trial 3),
# then timeout, cleared, cleared again; trials 4 to 6 are left and the test block is 7.
MET_AT = 3
LEFT = [4, 5, 6]


def _outcomes(records: list[dict[str, Any]]) -> dict[int, str]:
    return {r["trial"]: r["outcome"] for r in records if r["event"] == "trial_end"}


def _skips(records: list[dict[str, Any]]) -> list[tuple[int, int]]:
    return [(r["trial"], r["met_at"]) for r in records if r["event"] == "trial_skipped"]


def _plan_hash(printed: str) -> str:
    return next(line.split(": ")[1] for line in printed.splitlines()
                if line.startswith("plan sha256: "))


def test_a_practice_block_ends_at_its_criterion(tmp_path: Path) -> None:
    experiment = protocol_experiment(tmp_path, CRITERION)
    plan = run_cli("plan", experiment)
    assert plan.returncode == 0, plan.stderr
    assert "practice (practice, adaptive: until 2 cleared in a row, at most 6 trials)" in plan.stdout
    result = run_cli("run", experiment, "--out", tmp_path / "runs")
    assert result.returncode == 0, result.stderr
    folder = tmp_path / "runs" / "demo-realtime" / "P01"
    records = _records(folder)
    assert _outcomes(records) == {1: "timeout", 2: "cleared", 3: "cleared", 7: "cleared"}
    assert _skips(records) == [(trial, MET_AT) for trial in LEFT]
    assert sorted(p.name for p in folder.glob("trial-*")) == [
        f"trial-{n:03d}.mcap" for n in (1, 2, 3, 7)]
    # A simulated run does not rest between trials.
    assert not [r for r in records if r["event"].startswith("rest_")]
    again = run_cli("run", experiment, "--out", tmp_path / "runs")
    assert again.returncode == 0, again.stderr
    # Run again, the left trials count as done: nothing runs, nothing is written.
    assert "all 7 trials of P01 are done" in again.stdout, again.stdout
    assert _records(folder) == records
    # The plan's hash covers the rule, not its outcome: the run above, after the criterion
    # was met, resumed the session under its hash; another criterion is another plan,
    # which the session refuses to mix with its own.
    hashed = _plan_hash(plan.stdout)
    assert _plan_hash(run_cli("plan", experiment).stdout) == hashed
    other = dict(CRITERION, blocks=[dict(CRITERION["blocks"][0],  # type: ignore[index]
                                         until={"cleared_in_a_row": 3, "max_trials": 6}),
                                    CRITERION["blocks"][1]])  # type: ignore[index]
    changed = protocol_experiment(tmp_path, other, name="other.yaml")
    assert _plan_hash(run_cli("plan", changed).stdout) != hashed
    refused = run_cli("run", changed, "--out", tmp_path / "runs")
    assert refused.returncode == 2 and "the plan changed" in refused.stderr, refused.stderr


def test_a_resume_after_a_kill_mid_block_reaches_the_same_decision(tmp_path: Path) -> None:
    experiment = protocol_experiment(tmp_path, CRITERION)
    killed_out = tmp_path / "killed"
    folder = killed_out / "demo-realtime" / "P01"
    # Paced, so that the kill lands inside trial 2, between the criterion's two clears.
    process = subprocess.Popen(
        [sys.executable, "-m", "bikesim", "run", str(experiment), "--out", str(killed_out),
         "--pace", "1"], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 300
    while not any(r["event"] == "trial_start" and r["trial"] == 2 for r in _records(folder)):
        assert process.poll() is None, process.communicate()[1]
        assert time.monotonic() < deadline, "trial 2 never started"
        time.sleep(0.05)
    time.sleep(1.0)  # well inside the trial: the rider waits out a 2.5 s lag
    os.kill(process.pid, signal.SIGKILL)
    process.wait()
    before = _records(folder)
    assert _outcomes(before) == {1: "timeout"}, "the kill did not land inside trial 2"
    resumed = run_cli("run", experiment, "--out", killed_out)
    assert resumed.returncode == 0, resumed.stderr
    assert "trial 2: in flight when the previous run stopped" in resumed.stdout
    after = _records(folder)
    assert _outcomes(after) == {1: "timeout", 2: "cleared", 3: "cleared", 7: "cleared"}
    assert _skips(after) == [(trial, MET_AT) for trial in LEFT]
    # The same decision as a session that was never killed.
    whole = run_cli("run", experiment, "--out", tmp_path / "whole")
    assert whole.returncode == 0, whole.stderr
    reference = _records(tmp_path / "whole" / "demo-realtime" / "P01")
    assert _skips(after) == _skips(reference)
    assert _outcomes(after) == _outcomes(reference)
    # Nothing the participant rode is lost: the killed attempt's file is kept.
    assert list(folder.glob("trial-002.mcap.partial.failed-*"))
