"""Batch studies through the real lockstep simulation, libsumo and Dask.

Every batch here runs the demo experiment's population (4 participants, 12 trials)
or a small slice of the critical-gap recovery study; nothing is mocked.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import re
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pandas as pd
import pyarrow.parquet as pq
import pytest
import yaml

from bikesim.protocol.load import load_experiment
from bikesim.review.trial import open_trial
from bikesim.session.trial import run_trial
from bikesim.study import analysis
from bikesim.study.batch import RESULTS_FILE, run_batch
from bikesim.study.participant import BatchSpec, run_participant
from tests.conftest import DEMO, ROOT, run_cli
from tests.protocol.test_bad_input import assert_one_line_error

RECOVERY = ROOT / "experiments" / "critical-gap-recovery.yaml"
PARTICIPANTS = 4


def results(folder: Path) -> pd.DataFrame:
    return pd.read_parquet(folder / RESULTS_FILE)


def assert_same_results(folder: Path, reference: Path) -> None:
    """The two results.parquet hold exactly the same table: columns, types and every value,
    lists included (pyarrow compares them; pandas cannot compare list cells)."""
    mine, theirs = pq.read_table(folder / RESULTS_FILE), pq.read_table(reference / RESULTS_FILE)
    assert mine.schema.names == theirs.schema.names
    assert mine.equals(theirs), mine.to_pandas().compare(theirs.to_pandas())


@pytest.fixture(scope="module")
def one_worker_folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("one-worker")
    run_batch(BatchSpec(DEMO, PARTICIPANTS, "none", out), workers=1)
    return out


@pytest.fixture(scope="module")
def one_worker(one_worker_folder: Path) -> pd.DataFrame:
    return results(one_worker_folder)


def test_the_judged_gaps_are_the_riders_own_judgements(tmp_path: Path) -> None:
    """The gaps found from the traffic's events alone (as for a real participant) are the
    ones the noisy synthetic rider judged, with its decisions."""
    loaded = load_experiment(RECOVERY, population_size=2)
    pid = loaded.experiment.participants[0]
    mine = loaded.for_participant(pid)
    compared = 0
    for plan in loaded.trials_for(pid)[:4]:
        run_trial(mine, plan, pid, tmp_path / f"{plan.index}.mcap")
        view = open_trial(tmp_path / f"{plan.index}.mcap")
        presented = [e for e in view.events if e["kind"] == "gap_presented"]
        judged = view.summary["gaps_judged"]
        assert len(judged) == len(presented) >= 2
        for event, gap in zip(presented, judged, strict=True):
            assert gap["opened"] == pytest.approx(event["t"], abs=1e-9)
            assert gap["size"] == pytest.approx(event["available"], abs=1e-6)
            assert gap["accepted"] == event["accepted"]
            compared += 1
    assert compared >= 8


def test_the_demo_batch_has_a_row_per_trial_with_the_draws_and_measures(
        one_worker: pd.DataFrame) -> None:
    frame = one_worker
    assert list(frame["participant"].unique()) == ["S00001", "S00002", "S00003", "S00004"]
    assert len(frame) == PARTICIPANTS * 3  # the demo lists three trials
    assert set(frame["group"]) == {"children", "adults"}
    for column in ("param.critical_gap", "param.start_delay", "param.pedal_torque", "param.mass",
                   "start_delay", "time_to_spare", "crossing_time", "min_distance", "min_ttc",
                   "accepted_gap_achieved", "gaps_judged", "gaps_accepted"):
        assert column in frame.columns, column
    assert frame["error"].isna().all()
    # Each participant's draws are its own, the same in every one of its trials.
    per_person = frame.groupby("participant")["param.critical_gap"]
    assert (per_person.nunique() == 1).all()
    assert frame["param.critical_gap"].nunique() == PARTICIPANTS
    # The taken gap is the last judged one, as the rider decided.
    assert all(flags[-1] for flags in frame["gaps_accepted"] if len(flags))


def test_one_worker_two_workers_and_dask_give_identical_results(
        one_worker_folder: Path, tmp_path: Path) -> None:
    two = tmp_path / "two"
    run_batch(BatchSpec(DEMO, PARTICIPANTS, "none", two), workers=2)
    assert_same_results(two, one_worker_folder)
    with dask_cluster(workers=2) as address:
        dask = tmp_path / "dask"
        run_batch(BatchSpec(DEMO, PARTICIPANTS, "none", dask), scheduler=address)
        assert_same_results(dask, one_worker_folder)
        from distributed import Client

        # The batch stopped each worker's stack sampling, which slows the trial beside it.
        with Client(address, timeout="60s") as client:
            sampling = client.run(
                lambda dask_worker: dask_worker.periodic_callbacks["profile"].is_running())
            # A worker imports what a trial needs and not pandas, which only the driver
            # uses: every worker pays its imports before its first participant.
            with_pandas = client.run(lambda: "pandas" in sys.modules)
        assert len(sampling) == 2
        assert not any(sampling.values())
        assert not any(with_pandas.values())


def test_a_batch_ends_an_adaptive_practice_block_once_its_criterion_is_met(tmp_path: Path) -> None:
    """As in a session, a practice block with ``until`` runs until the rider has cleared
    ``cleared_in_a_row`` of its trials in a row; its later trials are not run."""
    experiment = yaml.safe_load(DEMO.read_text(encoding="utf-8"))
    experiment["traffic"]["scenario"] = str(ROOT / experiment["traffic"]["scenario"])
    experiment["protocol"] = {"stream": experiment.pop("trials")[0], "blocks": [
        {"name": "warm", "kind": "practice", "until": {"cleared_in_a_row": 2, "max_trials": 5}},
        {"name": "main", "repetitions": 2}]}
    path = tmp_path / "adaptive.yaml"
    path.write_text(json.dumps(experiment), encoding="utf-8")  # JSON is YAML
    done = run_cli("batch", path, "--participants", PARTICIPANTS, "--out", tmp_path / "out",
                   cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    frame = results(tmp_path / "out")
    unrun = 0
    for participant, rows in frame.groupby("participant"):
        practice = rows[rows["block"] == "warm"].sort_values("block_trial")
        outcomes = list(practice["outcome"])
        met = next((end for end in range(2, 6) if outcomes[end - 2:end] == ["cleared"] * 2), None)
        assert len(outcomes) == (5 if met is None else met), (participant, outcomes)
        assert list(practice["block_trial"]) == list(range(1, len(outcomes) + 1))
        assert (rows["block"] == "main").sum() == 2
        unrun += 5 - len(outcomes)
    assert unrun > 0, "no rider met the criterion early: the test shows nothing"
    assert f"{unrun} practice trials not run" in done.stdout


def test_a_batch_killed_with_sigkill_resumes_with_every_participant_once(
        one_worker: pd.DataFrame, one_worker_folder: Path, tmp_path: Path) -> None:
    out = tmp_path / "killed"
    batch = subprocess.Popen(
        [sys.executable, "-m", "bikesim", "batch", str(DEMO), "--participants", str(PARTICIPANTS),
         "--out", str(out), "--workers", "1"],
        cwd=tmp_path, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    finished = out / "participants"
    deadline = time.monotonic() + 120
    while not (finished.is_dir() and any(finished.glob("*.parquet"))):
        assert batch.poll() is None, "the batch ended before it could be killed"
        assert time.monotonic() < deadline
        time.sleep(0.05)
    os.killpg(batch.pid, signal.SIGKILL)  # the batch and its worker processes, mid-run
    batch.wait()
    assert not (out / RESULTS_FILE).exists()
    done_before = len(list(finished.glob("*.parquet")))
    assert 1 <= done_before < PARTICIPANTS
    again = run_cli("batch", DEMO, "--participants", PARTICIPANTS, "--out", out, cwd=tmp_path)
    assert again.returncode == 0, again.stderr
    assert f"skipped {done_before} finished earlier" in again.stdout
    frame = results(out)
    assert sorted(frame["participant"].unique()) == sorted(one_worker["participant"].unique())
    assert frame.groupby("participant").size().eq(3).all()
    assert_same_results(out, one_worker_folder)


def test_the_demo_batch_works_from_the_command_line(tmp_path: Path) -> None:
    done = run_cli("batch", DEMO, "--participants", "4", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert "ran 4 participants (12 trials" in done.stdout
    assert "trials/s; real-time factor" in done.stdout
    assert (tmp_path / "runs" / "demo-batch" / RESULTS_FILE).is_file()
    analysed = run_cli("analyze", tmp_path / "runs" / "demo-batch" / RESULTS_FILE, cwd=tmp_path)
    assert analysed.returncode == 0, analysed.stderr
    assert "critical gap, logistic regression" in analysed.stdout


def test_analyze_on_the_demo_batch_prints_short_numbers_and_what_it_cannot_estimate(
        one_worker_folder: Path, tmp_path: Path) -> None:
    """No number of more than 12 digits (Troutbeck's upper bound once printed as a
    116-digit integer), and each estimate the data cannot give is named with its reason."""
    results_file = one_worker_folder / RESULTS_FILE
    plot = tmp_path / "acceptance.png"
    done = run_cli("analyze", results_file, "--plot", plot, cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert plot.stat().st_size > 1000
    longest = max((len(run) for run in re.findall(r"\d+", done.stdout)), default=0)
    assert longest <= 12, longest
    report = analysis.analysis_report(results(one_worker_folder))
    flat = " ".join(done.stdout.replace("│", " ").split())  # a note wrapped over lines, joined
    unestimable = 0
    for name, estimate in (("logistic_critical_gap", "t_c"), ("troutbeck_critical_gap", "median"),
                           ("raff_critical_gap", "t_c")):
        for _, row in report[name].iterrows():
            if math.isnan(row[estimate]):
                assert row["note"].startswith(f"{analysis.NOT_ESTIMABLE}: "), (name, row["note"])
                unestimable += 1
    assert flat.count(analysis.NOT_ESTIMABLE) >= unestimable


def test_mcap_all_keeps_every_trial_file_and_records_the_same_results(
        one_worker: pd.DataFrame, tmp_path: Path) -> None:
    """With files kept every trial is recorded; without, nothing is: the results agree
    (recording observes the trial, it never changes it)."""
    out = tmp_path / "kept"
    run_batch(BatchSpec(DEMO, PARTICIPANTS, "all", out), workers=2)
    frame = results(out)
    assert len(frame) == len(one_worker)
    for relative, participant in zip(frame["file"], frame["participant"], strict=True):
        view = open_trial(out / relative)
        assert view.metadata["participant"] == participant
        assert view.metadata["participant_group"] in {"children", "adults"}
    assert one_worker["file"].isna().all()
    mine = frame.drop(columns="file")
    theirs = one_worker.drop(columns="file")
    for column in mine.columns:
        # repr of a Python float is exact, and equal for NaN (lists as Python lists).
        assert [repr(getattr(v, "tolist", lambda v=v: v)()) for v in mine[column]] == [
            repr(getattr(v, "tolist", lambda v=v: v)()) for v in theirs[column]], column


def test_a_failing_trial_is_a_row_with_its_error_and_the_participant_goes_on(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A fault injected into the second trial (run in this process, so that it can be)."""
    import bikesim.session.trial

    real = bikesim.session.trial.run_trial

    def failing(loaded: Any, plan: Any, participant: str, out_file: Path, **options: Any) -> Any:
        if plan.index == 2:
            raise RuntimeError("the rig's cable came loose")
        return real(loaded, plan, participant, out_file, **options)

    monkeypatch.setattr(bikesim.session.trial, "run_trial", failing)
    out = tmp_path / "failing"
    done = run_participant(BatchSpec(DEMO, 1, "failures", out), 0)
    outcomes = [row["outcome"] for row in done.rows]
    assert outcomes[1] == "error" and "error" not in (outcomes[0], outcomes[2])
    assert done.rows[1]["error"] == "RuntimeError: the rig's cable came loose"
    assert [row["file"] for row in done.rows] == [None, None, None]  # nothing failed inside a file


# --- bad input -------------------------------------------------------------------------

def with_population(tmp_path: Path, old: str, new: str) -> Path:
    text = DEMO.read_text(encoding="utf-8")
    assert text.count(old) == 1
    path = tmp_path / "bad.yaml"
    path.write_text(text.replace(old, new).replace(
        "scenario: traffic/two-lane-street", f"scenario: {ROOT / 'traffic' / 'two-lane-street'}"),
        encoding="utf-8")
    return path


def test_shares_that_do_not_sum_to_one_are_one_line(tmp_path: Path) -> None:
    bad = with_population(tmp_path, "    - name: adults\n      share: 0.5\n",
                          "    - name: adults\n      share: 0.4\n")
    result = run_cli("batch", bad, "--participants", "4", cwd=tmp_path)
    assert_one_line_error(result, "population", "shares sum to 0.9; they must sum to 1")
    assert not (tmp_path / "runs").exists()


def test_an_unknown_group_is_one_line(tmp_path: Path) -> None:
    """A protocol rule that chooses a bicycle for a group the population does not declare."""
    experiment = (ROOT / "experiments" / "plumert-pattern.yaml").read_text(encoding="utf-8")
    protocol = (ROOT / "protocols" / "gap-choice-single-lane.yaml").read_text(encoding="utf-8")
    protocol = protocol.replace("  - {max_height: 1.45,", "  - {group: teens, max_height: 1.45,")
    (tmp_path / "protocols").mkdir()
    (tmp_path / "protocols" / "gap-choice-single-lane.yaml").write_text(protocol, encoding="utf-8")
    bad = tmp_path / "plumert.yaml"
    bad.write_text(experiment.replace("scenario: traffic/one-lane",
                                      f"scenario: {ROOT / 'traffic' / 'one-lane'}"), encoding="utf-8")
    result = run_cli("batch", bad, "--participants", "3", cwd=tmp_path)
    assert_one_line_error(result, "bicycle_by_participant[0].group", "'teens'", "unknown group",
                          "age10, age12, adult")


def test_a_group_drawing_a_parameter_the_rider_lacks_is_one_line(tmp_path: Path) -> None:
    bad = with_population(tmp_path, "    - name: adults\n      share: 0.5\n",
                          "    - name: adults\n      share: 0.5\n      cruise_speed: 5\n")
    result = run_cli("batch", bad, "--participants", "4", cwd=tmp_path)
    assert_one_line_error(result, "population.groups[1].cruise_speed", "has no parameter cruise_speed")


def test_a_scheduler_that_does_not_answer_is_one_line_before_dasks_own_timeout(tmp_path: Path) -> None:
    started = time.monotonic()
    result = run_cli("batch", DEMO, "--participants", "2", "--scheduler",
                     f"tcp://127.0.0.1:{free_port()}", cwd=tmp_path)
    # Dask's own connect timeout is 30 s; bikesim's is 5 s. The interpreter's start-up on a loaded
    # two-core machine can take several seconds, so the bound lies between the two timeouts.
    assert time.monotonic() - started < 20.0
    assert_one_line_error(result, "--scheduler", "no Dask scheduler answers there within 5 s")
    assert not (tmp_path / "runs").exists()


def test_a_scheduler_port_out_of_range_is_refused_before_any_connection(tmp_path: Path) -> None:
    result = run_cli("batch", DEMO, "--participants", "2", "--scheduler", "tcp://127.0.0.1:70000",
                     cwd=tmp_path)
    # Not "no Dask scheduler answers there within 5 s": no connection was tried.
    assert_one_line_error(result, "--scheduler: 'tcp://127.0.0.1:70000': port 70000 is out of range")
    assert not (tmp_path / "runs").exists()


@pytest.mark.parametrize("content", [b"", b"participant,trial\nP01,1\n"])
def test_an_empty_or_foreign_file_passed_to_analyze_is_one_line(tmp_path: Path,
                                                               content: bytes) -> None:
    path = tmp_path / "results.parquet"
    path.write_bytes(content)
    assert_one_line_error(run_cli("analyze", path, cwd=tmp_path), str(path),
                          "cannot be read as a parquet results table")


def test_a_parquet_table_of_something_else_passed_to_analyze_is_one_line(tmp_path: Path) -> None:
    path = tmp_path / "other.parquet"
    pd.DataFrame({"a": [1, 2]}).to_parquet(path)
    assert_one_line_error(run_cli("analyze", path, cwd=tmp_path), str(path), "lacks the column(s)")
    empty = tmp_path / "empty.parquet"
    pd.DataFrame({"participant": pd.Series([], dtype=str)}).to_parquet(empty)
    assert_one_line_error(run_cli("analyze", empty, cwd=tmp_path), str(empty), "holds no trials")


# --- a real Dask cluster on this machine ---------------------------------------------------

def free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


@contextlib.contextmanager
def dask_cluster(workers: int) -> Iterator[str]:
    """``dask scheduler`` and ``workers`` × ``dask worker --nthreads 1`` processes on
    127.0.0.1; yields the scheduler's address once every worker has joined."""
    port = free_port()
    address = f"tcp://127.0.0.1:{port}"
    dask = [sys.executable, "-m", "dask"]
    quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
    processes = [subprocess.Popen([*dask, "scheduler", "--host", "127.0.0.1", "--port", str(port),
                                   "--no-dashboard"], **quiet)]
    try:
        processes += [subprocess.Popen([*dask, "worker", address, "--nthreads", "1", "--no-dashboard",
                                        "--memory-limit", "0"], **quiet) for _ in range(workers)]
        from distributed import Client

        with Client(address, timeout="60s") as client:
            client.wait_for_workers(workers, timeout=120)
        yield address
    finally:
        for process in reversed(processes):
            process.terminate()
        for process in processes:
            try:
                process.wait(timeout=20)
            except subprocess.TimeoutExpired:
                process.kill()


def test_a_second_batch_on_a_folder_in_use_is_refused_in_one_line(tmp_path: Path) -> None:
    """Two batches on one folder would run the same participants and replace each other's
    trial files: the second is refused while the first runs, in one line and before any work."""
    from tests.cli.test_sigterm import start_long_batch, wait_for_trials

    out, log = tmp_path / "batch", tmp_path / "first.log"
    first = start_long_batch(tmp_path, out, log, participants=2, workers=1)
    try:
        wait_for_trials(out, 1, first, log)
        second = run_cli("batch", tmp_path / "long.yaml", "--participants", "2", "--mcap", "all",
                         "--out", out)
        assert first.poll() is None, "the first batch must still be running"
    finally:
        os.killpg(first.pid, signal.SIGKILL)
        first.wait(timeout=60)
    assert_one_line_error(second, f"{out}: another bikesim batch is running in this folder; "
                                  "wait for it to end")
    assert second.stdout == ""
    assert not (out / "results.parquet").exists()


def test_a_batch_refused_before_any_work_leaves_no_folder(tmp_path: Path) -> None:
    out = tmp_path / "batch"
    refused = run_cli("batch", DEMO, "--participants", "2", "--out", out,
                      "--scheduler", "tcp://127.0.0.1:1")
    assert_one_line_error(refused, "--scheduler", "no Dask scheduler answers there")
    assert not out.exists()
