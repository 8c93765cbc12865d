"""The operator's commands as a session runs: notes land in session.jsonl with the time
they were given, a pause holds the next trial until resumed, and an end stops the session
before its next trial, which a later run then runs."""

from __future__ import annotations

import threading
import time
from datetime import UTC, datetime
from pathlib import Path

from bikesim.cli.run import TerminalReport
from bikesim.record.session import read_session_log
from bikesim.session.control import SessionControl
from bikesim.session.runner import SessionRequest, run_session
from tests.session.protocols import protocol_experiment

PROTOCOL = {"blocks": [{"name": "main", "repetitions": 2}]}


def _events(folder: Path) -> list[dict[str, object]]:
    return list(read_session_log(folder / "session.jsonl").records)


def test_a_note_and_an_end_before_the_first_trial(tmp_path: Path) -> None:
    experiment = protocol_experiment(tmp_path, PROTOCOL)
    control = SessionControl()
    before = datetime.now(UTC)
    control.note("the rider's helmet was adjusted")
    control.end_session()
    run_session(SessionRequest(experiment, out=tmp_path / "runs"), TerminalReport(), control)
    folder = tmp_path / "runs" / "demo-realtime" / "P01"
    records = _events(folder)
    assert [r["event"] for r in records] == ["session_start", "note", "session_ended"]
    note = records[1]
    assert note["text"] == "the rider's helmet was adjusted"
    given = datetime.fromisoformat(str(note["given_at"]))
    assert before <= given <= datetime.fromisoformat(str(note["wall_time"]))
    assert not list(folder.glob("trial-*"))
    # The operator's end is not the plan's: a later run goes on with both trials.
    run_session(SessionRequest(experiment, out=tmp_path / "runs"), TerminalReport(), SessionControl())
    assert [r["outcome"] for r in _events(folder) if r["event"] == "trial_end"] == ["cleared"] * 2


class _Notices(TerminalReport):
    def __init__(self) -> None:
        super().__init__()
        self.lines: list[str] = []

    def notice(self, line: str) -> None:
        self.lines.append(line)


def test_operator_go_without_a_rig_says_the_synthetic_riders_traffic_starts_at_once(
        tmp_path: Path) -> None:
    experiment = protocol_experiment(tmp_path, {**PROTOCOL, "start": "operator_go"})
    control = SessionControl()
    control.end_session()  # the notices come before the first trial
    report = _Notices()
    run_session(SessionRequest(experiment, out=tmp_path / "runs", realtime=True), report, control)
    assert ("operator_go: the synthetic rider's traffic starts at once; the rule waits for a "
            "participant on --rig") in report.lines
    assert not any("operator's Go" in line for line in report.lines)


def test_a_pause_holds_the_next_trial_until_resumed(tmp_path: Path) -> None:
    experiment = protocol_experiment(tmp_path, PROTOCOL)
    control = SessionControl()
    control.pause_after_trial()
    held = 0.5  # s
    folder = tmp_path / "runs" / "demo-realtime" / "P01"

    def resume_once_held() -> None:
        deadline = time.monotonic() + 120
        # The order of the log's records, checked below, shows the trial waited.
        while not any(r["event"] == "rest_start" for r in _events(folder)) \
                and time.monotonic() < deadline:
            time.sleep(0.01)
        time.sleep(held)
        control.resume()

    resumer = threading.Thread(target=resume_once_held)
    resumer.start()
    run_session(SessionRequest(experiment, out=tmp_path / "runs"), TerminalReport(), control)
    resumer.join()
    records = _events(folder)
    kinds = [(r["event"], r.get("kind")) for r in records if r["event"] not in ("session_start",)]
    assert kinds[:3] == [("rest_start", "pause"), ("rest_end", "pause"), ("trial_start", None)]
    pause = [datetime.fromisoformat(str(r["wall_time"])) for r in records[1:3]]
    assert (pause[1] - pause[0]).total_seconds() >= held
    assert [r["outcome"] for r in records if r["event"] == "trial_end"] == ["cleared"] * 2


def test_a_break_until_go_lasts_until_the_operators_go(tmp_path: Path) -> None:
    experiment = protocol_experiment(tmp_path, {
        "blocks": [{"name": "first"}, {"name": "second"}],
        "breaks": [{"after_block": "first", "until_go": True}]})
    control = SessionControl()
    folder = tmp_path / "runs" / "demo-realtime" / "P01"
    held = 0.5  # s the operator waits before Go
    given: list[datetime] = []

    def go_once_resting() -> None:
        deadline = time.monotonic() + 300
        while not any(r["event"] == "rest_start" for r in _events(folder)) \
                and time.monotonic() < deadline:
            time.sleep(0.01)
        time.sleep(held)
        given.append(datetime.now(UTC))
        control.go()

    giver = threading.Thread(target=go_once_resting)
    giver.start()
    # A break is a paced session's: --pace 20 runs each trial at twenty times real time.
    run_session(SessionRequest(experiment, out=tmp_path / "runs", pace=20.0), TerminalReport(),
                control)
    giver.join()
    records = _events(folder)
    names = [(r["event"], r.get("kind"), r.get("trial")) for r in records[1:]]
    assert names == [("trial_start", None, 1), ("trial_end", None, 1),
                     ("rest_start", "break", None), ("rest_end", "break", None),
                     ("trial_start", None, 2), ("trial_end", None, 2)]
    ended = datetime.fromisoformat(str(records[4]["wall_time"]))
    assert ended >= given[0]  # not before the Go
