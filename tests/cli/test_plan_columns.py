"""Trial files and results tables say where each trial comes from in its protocol (block,
trial in block, kind, condition, factor levels, repetition), and the protocol's
``measures:`` chooses the measure columns ``run`` and ``review`` print; with real runs,
SUMO and MCAP files."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pandas as pd
import pytest

from bikesim.protocol.load import load_experiment
from bikesim.protocol.planning import PLAN_COLUMNS, TrialPlan
from bikesim.review.tables import result_columns
from bikesim.review.trial import open_trial
from tests.cli.test_run_review import table_rows
from tests.conftest import ROOT, run_cli

PROTOCOL = """
protocol:
  end: {{timeout: 12}}
  {measures}
  stream:
    lanes:
      near_1: {{lag: 1.5, gaps: [{{factor: gap}}], speed: 8.0}}
  blocks:
    - name: warmup
      kind: practice
      factors: {{gap: [5.0]}}
    - name: test
      kind: test
      factors: {{gap: [2.0, 4.5]}}
      repetitions: 2
"""
EXPERIMENT = f"""
name: blocks
seed: 11
traffic: {{scenario: "{ROOT / 'traffic' / 'one-lane'}"}}
rider: {{critical_gap: 3.0, pedal_torque: 40.0}}
participants: [P01]
"""
CHOSEN = "measures: [start_moving, outcome, sumo_collisions]"
POPULATION = """
population:
  groups:
    - {name: all, share: 1.0}
"""


def _experiment(folder: Path, measures: str, extra: str = "") -> Path:
    path = folder / "blocks.yaml"
    path.write_text(EXPERIMENT + PROTOCOL.format(measures=measures) + extra)
    return path


def _place(plan: TrialPlan) -> str:
    """The block cell, from its definition: block, trial in block, repetition."""
    return (f"{plan.block}: {plan.block_trial}, rep {plan.repetition}"
            + (" (practice)" if plan.block_kind == "practice" else ""))


def _seconds(value: float | None) -> str:
    return "—" if value is None else f"{value:.3f} s"


@pytest.fixture(scope="module")
def chosen(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, Any]:
    """A session of the protocol that lists its own measures: the experiment, its
    participant's folder and ``bikesim run``'s output."""
    folder = tmp_path_factory.mktemp("chosen")
    experiment = _experiment(folder, CHOSEN)
    done = run_cli("run", experiment, "--out", folder / "runs")
    assert done.returncode == 0, done.stderr
    return experiment, folder / "runs" / "blocks" / "P01", done


def test_run_prints_the_protocols_measures_in_order_and_each_trials_block(
        chosen: tuple[Path, Path, Any]) -> None:
    experiment, participant, done = chosen
    plans = load_experiment(experiment).trials_for("P01")
    rows = [row for row in table_rows(done.stdout) if len(row) == 7]
    assert [row[0] for row in rows] == [str(plan.index) for plan in plans]
    for plan, row in zip(plans, rows, strict=True):
        summary = open_trial(participant / f"trial-{plan.index:03d}.mcap").summary
        # start_moving, outcome, sumo_collisions as listed, the timing check, the plan.
        assert row[1:4] == [_seconds(summary["start_moving"]), summary["outcome"],
                            str(len(summary["sumo_collisions"]))]
        assert row[4].endswith(" ms")
        assert row[5:] == [_place(plan), f"gap={dict(plan.factors)['gap']}"]
    header = next(line for line in done.stdout.splitlines() if "trial" in line and "┃" in line)
    assert [cell.strip() for cell in header.strip().strip("┃").split("┃")] == [
        "trial", "start moving", "outcome", "SUMO collisions", "max |achieved−designed|",
        "block: trial, repetition", "factors"]
    # A measure the protocol does not list is not printed.
    assert "accepted gap" not in done.stdout and "time to spare" not in done.stdout
    # Four test trials: two conditions, each twice, after one practice trial.
    assert [(p.block, p.block_trial, p.repetition) for p in plans] == [
        ("warmup", 1, 1), ("test", 1, 1), ("test", 2, 1), ("test", 3, 2), ("test", 4, 2)]


def test_each_trial_file_records_its_plan_and_the_studys_measures(
        chosen: tuple[Path, Path, Any]) -> None:
    experiment, participant, _done = chosen
    for plan in load_experiment(experiment).trials_for("P01"):
        metadata = open_trial(participant / f"trial-{plan.index:03d}.mcap").metadata
        record = plan.record()
        assert {key: metadata[key] for key in PLAN_COLUMNS} == {
            key: str(record[key]) for key in PLAN_COLUMNS}
        assert metadata["factors"] == f'{{"gap": {dict(plan.factors)["gap"]}}}'
        assert metadata["measures"] == '["start_moving","outcome","sumo_collisions"]'


def test_review_prints_the_files_measures_and_blocks_and_its_table_has_the_plan(
        chosen: tuple[Path, Path, Any], tmp_path: Path) -> None:
    experiment, participant, done = chosen
    run_rows = [row for row in table_rows(done.stdout) if len(row) == 7]
    plans = load_experiment(experiment).trials_for("P01")
    # One file: the very row the run printed.
    one = run_cli("review", participant / "trial-002.mcap")
    assert one.returncode == 0, one.stderr
    assert run_rows[1] in table_rows(one.stdout)
    # The folder: experiment, participant, trial, the measures, the plan.
    table = tmp_path / "trials.parquet"
    folder = run_cli("review", participant, "--parquet", table)
    assert folder.returncode == 0, folder.stderr
    rows = [row for row in table_rows(folder.stdout) if len(row) == 8]
    assert [row[2:] for row in rows] == [
        [run_row[0], *run_row[1:4], *run_row[5:]] for run_row in run_rows]
    frame = pd.read_parquet(table)
    for plan, record in zip(plans, frame.to_dict("records"), strict=True):
        expected = plan.record()
        assert {key: record[key] for key in PLAN_COLUMNS} == {key: expected[key] for key in PLAN_COLUMNS}
        assert record["factor.gap"] == dict(plan.factors)["gap"]
    # The written table keeps every measure, whatever the protocol prints.
    assert {"accepted_gap_designed", "time_to_spare", "min_ttc"} <= set(frame.columns)


def test_the_default_measures_are_printed_when_the_protocol_lists_none(tmp_path: Path) -> None:
    experiment = _experiment(tmp_path, "")
    done = run_cli("run", experiment, "--out", tmp_path / "runs")
    assert done.returncode == 0, done.stderr
    assert result_columns() == (
        "trial", "outcome", "accepted gap (designed→achieved)", "start delay", "crossing time",
        "time to spare", "min distance", "min TTC", "collisions", "max |achieved−designed|",
        "block: trial, repetition", "factors")
    # A cell too wide for the terminal wraps onto a line of its own, with no trial number.
    rows = [row for row in table_rows(done.stdout)
            if len(row) == len(result_columns()) and row[0].isdigit()]
    plans = load_experiment(experiment).trials_for("P01")
    assert len(rows) == len(plans)
    for plan, row in zip(plans, rows, strict=True):
        summary = open_trial(tmp_path / "runs" / "blocks" / "P01" / f"trial-{plan.index:03d}.mcap"
                             ).summary
        assert (row[1], row[3], row[8]) == (summary["outcome"], _seconds(summary["start_delay"]),
                                            str(len(summary["collisions"])))
        assert _place(plan).startswith(row[10])


def test_a_batchs_results_have_each_trials_block_factor_levels_and_repetition(
        tmp_path: Path) -> None:
    experiment = _experiment(tmp_path, CHOSEN, POPULATION)
    out = tmp_path / "batch"
    done = run_cli("batch", experiment, "--participants", "1", "--mcap", "none", "--out", out)
    assert done.returncode == 0, done.stderr
    frame = pd.read_parquet(out / "results.parquet")
    loaded = load_experiment(experiment, population_size=1)
    plans = loaded.trials_for(loaded.experiment.participants[0])
    assert [(r["block"], r["block_kind"], r["block_trial"], r["repetition"], r["factor.gap"])
            for r in frame.to_dict("records")] == [
        (p.block, p.block_kind, p.block_trial, p.repetition, dict(p.factors)["gap"]) for p in plans]
