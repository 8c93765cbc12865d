"""Deciding how to resume a participant's session from its folder and its log: the plan
hash, the decision per trial, what a changed plan is reported as, and the file moves."""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import orjson
import pytest

from bikesim.errors import BikesimError, InputError, WriteError
from bikesim.record.resume import (
    SessionPlan,
    Study,
    TrialFiles,
    TrialLog,
    decide,
    describe_change,
    diff_paths,
    existing_sessions,
    plan_sha256,
    prepare_session,
    scan_folder,
    start_session,
    trial_logs,
)
from bikesim.record.session import SessionLog, move_without_overwriting, read_session_log

CONDITIONS = ({"near": {"lag": 2.0, "gaps": [1.5, 2.5]}},
              {"near": {"lag": 1.5, "gaps": [3.0]}},
              {"near": {"lag": 1.0, "gaps": [4.0, 2.0]}})


def study(plan: tuple[dict[str, Any], ...] = CONDITIONS, sha: str = "a" * 64,
          resolved: dict[str, Any] | None = None) -> Study:
    return Study("short", "P01", 7, sha, tuple(range(1, len(plan) + 1)), plan, resolved)


def test_the_plan_hash_is_sha256_of_the_canonical_json_and_follows_from_the_log(tmp_path: Path) -> None:
    expected = hashlib.sha256(
        b'{"experiment_sha256":"' + b"a" * 64 + b'","plan":[{"near":{"gaps":[1.5,2.5],"lag":2.0}},'
        b'{"near":{"gaps":[3.0],"lag":1.5}},{"near":{"gaps":[4.0,2.0],"lag":1.0}}]}').hexdigest()
    assert plan_sha256("a" * 64, CONDITIONS) == study().plan_sha256 == expected
    # Key order does not matter; every value does, and so does the experiment hash.
    shuffled = ({"near": {"gaps": [1.5, 2.5], "lag": 2.0}}, *CONDITIONS[1:])
    assert plan_sha256("a" * 64, shuffled) == expected
    assert plan_sha256("a" * 64, ({"near": {"lag": 2.0, "gaps": [1.5, 2.6]}}, *CONDITIONS[1:])) != expected
    assert plan_sha256("b" * 64, CONDITIONS) != expected
    assert plan_sha256("a" * 64, CONDITIONS[:2]) != expected
    # Written to the log and read back, the start record gives the same hash again.
    log = SessionLog(tmp_path / "session.jsonl")
    log.append("session_start", **study().start_record(1))
    start = read_session_log(log.path).records[0]
    assert start["plan_sha256"] == plan_sha256(start["protocol_sha256"], start["plan"]) == expected


def decided(files: dict[int, TrialFiles], logs: dict[int, TrialLog]) -> list[tuple[Any, ...]]:
    return [(d.index, d.action, d.failure, d.moves, d.drop_link)
            for d in decide(Path("f"), [1, 2, 3], files, logs)]


def test_finished_trials_are_skipped_and_the_one_in_flight_is_run_again_with_its_partial_kept() -> None:
    files = {1: TrialFiles(final=True), 2: TrialFiles(partial=True)}
    logs = {1: TrialLog("trial_end", "cleared"), 2: TrialLog("trial_start")}
    assert decided(files, logs) == [
        (1, "done", None, (), False),
        (2, "run", "in flight when the previous run stopped",
         (("trial-002.mcap.partial", "trial-002.mcap.partial.failed-1"),), False),
        (3, "run", None, (), False)]


def test_failed_copies_are_numbered_on_and_never_reused() -> None:
    files = {2: TrialFiles(partial=True, failed=(1, 3))}
    decision = decide(Path("f"), [2], files, {2: TrialLog("trial_start")})[0]
    assert decision.moves == (("trial-002.mcap.partial", "trial-002.mcap.partial.failed-4"),)
    # A recovered file beside its partial: both kept, numbered in turn.
    files = {2: TrialFiles(final=True, partial=True, failed=(1,),
                           file_result=("aborted", "recovered from ..."))}
    decision = decide(Path("f"), [2], files, {2: TrialLog("trial_start")})[0]
    assert decision.action == "run"
    assert decision.moves == (("trial-002.mcap.partial", "trial-002.mcap.partial.failed-2"),
                              ("trial-002.mcap", "trial-002.mcap.failed-3"))


def test_an_aborted_trial_is_run_again_and_its_finished_file_kept_as_failed() -> None:
    logs = {1: TrialLog("trial_end", "cleared"),
            2: TrialLog("trial_end", "aborted", "interrupted by the operator")}
    files = {1: TrialFiles(final=True), 2: TrialFiles(final=True)}
    assert decided(files, logs)[1] == (2, "run", "aborted (interrupted by the operator)",
                                       (("trial-002.mcap", "trial-002.mcap.failed-1"),), False)
    # Its file already moved by a run that stopped before logging the failure: run it again.
    assert decided({1: TrialFiles(final=True), 2: TrialFiles(failed=(1,))}, logs)[1] == (
        2, "run", "aborted (interrupted by the operator)", (), False)


def test_a_complete_file_the_log_missed_is_adopted_not_ridden_twice() -> None:
    logs = {1: TrialLog("trial_end", "cleared"), 2: TrialLog("trial_start")}
    files = {1: TrialFiles(final=True), 2: TrialFiles(final=True, file_result=("timeout", "x"))}
    decisions = decide(Path("f"), [1, 2, 3], files, logs)
    assert [(d.action, d.outcome) for d in decisions] == [("done", "cleared"), ("adopt", "timeout"),
                                                         ("run", None)]
    # Stopped inside the finishing rename: one file under both names.
    linked = {2: TrialFiles(final=True, partial=True, linked=True, file_result=("cleared", ""))}
    assert decided({**files, **linked}, logs)[1] == (2, "adopt", None, (), True)
    # A finished file that is not this trial's, or is unreadable, is kept and the trial re-run.
    strange = {2: TrialFiles(final=True, file_result=None)}
    assert decided({**files, **strange}, logs)[1] == (
        2, "run", "in flight when the previous run stopped",
        (("trial-002.mcap", "trial-002.mcap.failed-1"),), False)


def test_a_partial_the_writer_finished_is_renamed_and_adopted_not_ridden_twice() -> None:
    """Killed after the file's last byte and before its rename: the trial is finished."""
    logs = {1: TrialLog("trial_end", "cleared"), 2: TrialLog("trial_start")}
    files = {1: TrialFiles(final=True), 2: TrialFiles(partial=True,
                                                      partial_result=("cleared", "crossed"))}
    decision = decide(Path("f"), [1, 2, 3], files, logs)[1]
    assert (decision.action, decision.outcome, decision.reason, decision.moves) == (
        "adopt", "cleared", "crossed", (("trial-002.mcap.partial", "trial-002.mcap"),))
    assert decision.completes_name and not decision.drop_link
    assert decision.describe() == (
        "trial 2: already done (cleared), trial-002.mcap; the run stopped after the file's last "
        "byte, before renaming it from trial-002.mcap.partial: it is renamed and its end logged "
        "now")
    # Logged neither start nor end (killed before the log's write reached the disk): the same.
    assert decide(Path("f"), [2], files, {})[0].completes_name
    # A finished partial of an aborted trial is not a trial done: kept, and run again.
    aborted = {2: TrialFiles(partial=True, partial_result=("aborted", "KeyboardInterrupt"))}
    assert decided({**files, **aborted}, logs)[1] == (
        2, "run", "in flight when the previous run stopped",
        (("trial-002.mcap.partial", "trial-002.mcap.partial.failed-1"),), False)
    # Nor is one the log records as ended aborted.
    assert decided(files, {**logs, 2: TrialLog("trial_end", "aborted", "boom")})[1] == (
        2, "run", "aborted (boom)",
        (("trial-002.mcap.partial", "trial-002.mcap.partial.failed-1"),), False)


def test_start_session_completes_the_name_of_a_finished_partial_and_logs_its_end(
        tmp_path: Path) -> None:
    root = tmp_path / "P01"
    write_log(root, {"event": "session_start", **study().start_record(1)},
              {"event": "trial_start", "trial": 1})
    (root / "trial-001.mcap.partial").write_bytes(b"one")
    files = {1: TrialFiles(partial=True, partial_result=("timeout", "no crossing within 9 s"))}
    decisions = decide(root, [1, 2, 3], files, trial_logs(read_session_log(
        root / "session.jsonl").records))
    plan = SessionPlan(root, 1, "resume", decisions)
    assert (plan.done, plan.to_run) == ((1,), (2, 3))
    start_session(plan, study())
    assert sorted(p.name for p in root.iterdir()) == ["session.jsonl", "trial-001.mcap"]
    assert (root / "trial-001.mcap").read_bytes() == b"one"
    end = read_session_log(root / "session.jsonl").records[-1]
    assert {k: v for k, v in end.items() if k != "wall_time"} == {
        "event": "trial_end", "trial": 1, "file": "trial-001.mcap", "outcome": "timeout",
        "reason": "no crossing within 9 s", "logged_after_restart": True,
        "renamed_from": "trial-001.mcap.partial"}


def test_a_trial_started_but_never_written_is_run_again() -> None:
    decision = decide(Path("f"), [1], {}, {1: TrialLog("trial_start")})[0]
    assert (decision.action, decision.moves) == ("run", ())
    assert decision.describe() == ("trial 1: in flight when the previous run stopped; no file of it "
                                   "was written; running it again")


def test_a_finished_trial_whose_file_is_gone_is_refused() -> None:
    with pytest.raises(InputError, match="trial-002.mcap: is missing, but session.jsonl records "
                                         r"trial 2 as finished \(cleared\)"):
        decide(Path("f"), [1, 2], {1: TrialFiles(final=True)},
               {1: TrialLog("trial_end", "cleared"), 2: TrialLog("trial_end", "cleared")})


def test_the_last_record_of_a_trial_decides() -> None:
    records = [{"event": "trial_start", "trial": 1}, {"event": "trial_end", "trial": 1,
                                                      "outcome": "aborted", "reason": "boom"},
               {"event": "trial_failed", "trial": 1}, {"event": "trial_start", "trial": 1},
               {"event": "trial_end", "trial": 1, "outcome": "cleared", "reason": ""},
               {"event": "session_resume", "trial": 9}, {"event": "trial_start", "trial": 2}]
    assert trial_logs(records) == {1: TrialLog("trial_end", "cleared", ""), 2: TrialLog("trial_start")}


def test_a_changed_plan_is_named_in_one_line() -> None:
    resolved = {"rider": {"critical_gap": 3.0}, "trials": [{"gaps": [1.5, 2.5]}]}
    old = study(resolved=resolved).start_record(1)
    changed = ({"near": {"lag": 2.0, "gaps": [1.5, 2.6]}}, *CONDITIONS[1:])
    text = describe_change(old, study(changed, "b" * 64, {"rider": {"critical_gap": 3.0},
                                                          "trials": [{"gaps": [1.5, 2.6]}]}))
    assert text == ("the conditions of trial 1 differ (near.gaps[1] 2.5 → 2.6); the resolved "
                    f"experiment's sha256 changed ({'a' * 12} → {'b' * 12})")
    text = describe_change(old, study(CONDITIONS, "c" * 64, {**resolved, "rider": {"critical_gap": 3.5}}))
    assert text == (f"the resolved experiment's sha256 changed ({'a' * 12} → {'c' * 12}) at "
                    "rider.critical_gap 3.0 → 3.5")
    text = describe_change(old, study((*CONDITIONS[:2], changed[0], changed[0]), "a" * 64))
    assert text == ("3 → 4 trials; the conditions of trial 3 differ (near.lag 1.0 → 2.0, "
                    "near.gaps[0] 4.0 → 1.5, near.gaps[1] 2.0 → 2.6)")
    assert diff_paths({"a": [1, 2], "b": 1}, {"a": [1, 2, 3], "c": 2}) == [
        "a [1,2] → [1,2,3]", "c added", "b removed"]


def write_log(folder: Path, *records: dict[str, Any]) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    log = SessionLog(folder / "session.jsonl")
    for record in records:
        log.append(**record)


def test_prepare_session_reads_only_and_a_changed_plan_writes_nothing(tmp_path: Path) -> None:
    root = tmp_path / "P01"
    assert prepare_session(root, study()).kind == "new" and not root.exists()
    write_log(root, {"event": "session_start", **study().start_record(1)},
              {"event": "trial_start", "trial": 1}, {"event": "trial_end", "trial": 1,
                                                      "outcome": "cleared", "reason": ""},
              {"event": "trial_start", "trial": 2})
    (root / "trial-001.mcap").write_bytes(b"one")
    (root / "trial-002.mcap.partial").write_bytes(b"two")
    before = {p.name: p.read_bytes() for p in root.iterdir()}
    plan = prepare_session(root, study())
    assert (plan.kind, plan.number, plan.done, plan.to_run) == ("resume", 1, (1,), (2, 3))
    assert {p.name: p.read_bytes() for p in root.iterdir()} == before
    with pytest.raises(InputError) as refused:
        prepare_session(root, study(sha="d" * 64))
    assert str(refused.value) == (
        f"{root}: the plan changed since session 1 of P01 began: the resolved experiment's sha256 "
        f"changed ({'a' * 12} → {'d' * 12}); bikesim does not mix two plans in one session: pass "
        f"--new-session to start session 2 in {root / 'session-2'}, or another --out")
    assert {p.name: p.read_bytes() for p in root.iterdir()} == before
    fresh = prepare_session(root, study(sha="d" * 64), new_session=True)
    assert (fresh.kind, fresh.folder, fresh.to_run) == ("new", root / "session-2", (1, 2, 3))

    start_session(plan, study())
    assert sorted(p.name for p in root.iterdir()) == [
        "session.jsonl", "trial-001.mcap", "trial-002.mcap.partial.failed-1"]
    assert (root / "trial-002.mcap.partial.failed-1").read_bytes() == b"two"
    records = read_session_log(root / "session.jsonl").records
    assert [r["event"] for r in records[-2:]] == ["session_resume", "trial_failed"]
    assert records[-2]["done"] == [1] and records[-2]["to_run"] == [2, 3]
    assert records[-1]["kept"] == ["trial-002.mcap.partial.failed-1"] and records[-1]["trial"] == 2

    start_session(fresh, study(sha="d" * 64))
    assert existing_sessions(root) == [1, 2]
    assert prepare_session(root, study(sha="d" * 64)).number == 2
    with pytest.raises(InputError, match="since session 2 of P01 began"):
        prepare_session(root, study())


def test_a_folder_with_trials_but_no_session_start_is_refused(tmp_path: Path) -> None:
    (tmp_path / "trial-001.mcap").write_bytes(b"x")
    with pytest.raises(InputError, match=r"no session_start record in session\.jsonl"):
        prepare_session(tmp_path, study())


def test_a_log_cut_short_in_its_first_record_with_no_trial_begins_the_session(tmp_path: Path
                                                                            ) -> None:
    """The disk filled (or the power failed) while ``session_start`` was written: no trial
    ran, so the session begins now, its first record on a line after the damaged one."""
    (tmp_path / "session.jsonl").write_bytes(b'{"event":"session_start","wall_ti')
    plan = prepare_session(tmp_path, study())
    assert (plan.kind, plan.number, plan.to_run) == ("new", 1, (1, 2, 3))
    start_session(plan, study())
    read = read_session_log(tmp_path / "session.jsonl")
    assert [r["event"] for r in read.records] == ["session_start"]
    assert read.damaged_lines == (1,)


def test_a_record_the_disk_does_not_take_is_one_error_naming_the_log() -> None:
    """``/dev/full`` answers every write with ENOSPC, as a full disk does."""
    with pytest.raises(WriteError) as refused:
        SessionLog(Path("/dev/full")).append("trial_end", trial=1)
    assert str(refused.value) == ("/dev/full: cannot write it: No space left on device; the "
                                  "trial_end record is not logged")


def test_a_record_cut_short_by_the_disk_is_taken_back(tmp_path: Path) -> None:
    """A file-size limit a few bytes past the log's end (as a quota): the record's first
    bytes are written, the rest refused, and the log must end where it ended before."""
    path = tmp_path / "session.jsonl"
    SessionLog(path).append("session_start", seed=1)
    before = path.read_bytes()
    script = (
        "import resource, signal, sys\n"
        "from pathlib import Path\n"
        "from bikesim.errors import WriteError\n"
        "from bikesim.record.session import SessionLog\n"
        "signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # EFBIG, not death, past the limit\n"
        f"resource.setrlimit(resource.RLIMIT_FSIZE, ({len(before) + 10}, {len(before) + 10}))\n"
        "try:\n"
        f"    SessionLog(Path({str(path)!r})).append('trial_start', trial=1)\n"
        "except WriteError as exc:\n"
        "    print(exc)\n")
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          check=True)
    assert done.stdout == f"{path}: cannot write it: File too large; the trial_start record is not logged\n"
    assert path.read_bytes() == before


def test_a_write_cut_short_is_skipped_and_the_next_record_starts_its_own_line(tmp_path: Path) -> None:
    path = tmp_path / "session.jsonl"
    log = SessionLog(path)
    log.append("session_start", seed=1)
    with open(path, "ab") as stream:
        stream.write(b'{"event":"trial_st')  # a power cut in the middle of a write
    log.append("trial_start", trial=1)
    read = read_session_log(path)
    assert [r["event"] for r in read.records] == ["session_start", "trial_start"]
    assert read.damaged_lines == (2,)
    assert [orjson.loads(line)["event"] for i, line in enumerate(path.read_text().splitlines())
            if i != 1] == ["session_start", "trial_start"]


def test_scan_sees_partials_failed_copies_and_one_file_under_two_names(tmp_path: Path) -> None:
    (tmp_path / "trial-001.mcap").write_bytes(b"1")
    os.link(tmp_path / "trial-001.mcap", tmp_path / "trial-001.mcap.partial")
    (tmp_path / "trial-002.mcap.partial").write_bytes(b"2")
    (tmp_path / "trial-002.mcap.partial.failed-1").write_bytes(b"2")
    (tmp_path / "trial-002.mcap.failed-2").write_bytes(b"2")
    (tmp_path / "trial-003.mcap.recovering").write_bytes(b"3")
    (tmp_path / "notes.txt").write_bytes(b"")
    assert scan_folder(tmp_path) == {1: TrialFiles(final=True, partial=True, linked=True),
                                     2: TrialFiles(partial=True, failed=(1, 2))}


def test_a_move_never_replaces_a_file(tmp_path: Path) -> None:
    (tmp_path / "a").write_bytes(b"a")
    (tmp_path / "b").write_bytes(b"b")
    with pytest.raises(BikesimError, match="already exists"):
        move_without_overwriting(tmp_path, "a", "b")
    assert (tmp_path / "a").read_bytes() == b"a" and (tmp_path / "b").read_bytes() == b"b"
    move_without_overwriting(tmp_path, "a", "c")
    assert not (tmp_path / "a").exists() and (tmp_path / "c").read_bytes() == b"a"
