"""``bikesim review DIR``: one row per finished trial under a participant's or an experiment's
folder, unfinished ones named, and the table exported as CSV or Parquet."""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import get_args

import orjson
import pandas as pd
import pytest

from bikesim.protocol.protocol import DEFAULT_MEASURES, MeasureName
from bikesim.review import open_trial
from bikesim.review.tables import folder_columns
from tests.cli.test_run_review import WIDE, table_rows
from tests.conftest import DEMO, run_cli


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Two participants of the demo run by ``bikesim run``, and one unfinished trial file."""
    out = tmp_path_factory.mktemp("runs")
    for participant in ("P01", "P02"):
        done = run_cli("run", DEMO, "--participant", participant, "--out", out, cwd=out)
        assert done.returncode == 0, done.stderr
    # A trial that never finished leaves its .partial file behind.
    shutil.copy(out / "demo" / "P02" / "trial-003.mcap", out / "demo" / "P02" / "trial-004.mcap.partial")
    return out


def session_outcomes(folder: Path) -> dict[tuple[str, str], str]:
    """(participant, trial) → outcome, as ``bikesim run`` logged them in session.jsonl."""
    outcomes = {}
    for log in folder.rglob("session.jsonl"):
        for entry in map(orjson.loads, log.read_text().splitlines()):
            if entry["event"] == "trial_end":
                outcomes[(log.parent.name, str(entry["trial"]))] = entry["outcome"]
    return outcomes


def seconds(value: float | None) -> str:
    return "—" if value is None else f"{value:.3f} s"


def test_an_experiment_folder_is_one_row_per_trial_and_names_the_unfinished(runs: Path) -> None:
    folder = runs / "demo"
    done = run_cli("review", folder, cwd=runs, columns=WIDE)
    assert done.returncode == 0, done.stderr
    rows = [row for row in table_rows(done.stdout) if len(row) == len(folder_columns(DEFAULT_MEASURES))]
    outcomes = session_outcomes(folder)
    assert [(row[1], row[2]) for row in rows] == sorted(outcomes)
    for row in rows:
        participant, trial = row[1], row[2]
        summary = open_trial(folder / participant / f"trial-{int(trial):03d}.mcap").summary
        assert row[0] == "demo"
        assert row[3] == outcomes[(participant, trial)] == summary["outcome"]
        assert row[5] == seconds(summary["start_delay"])
        assert row[6] == seconds(summary["crossing_time"])
        assert row[8] == ", ".join(f"{lane['lane']} {lane['min_distance']['value']:.2f} m"
                                   for lane in summary["lanes"])
    unfinished = folder / "P02" / "trial-004.mcap.partial"
    assert f"skipped 1 unfinished trial file (.partial): {unfinished}" in done.stdout


def test_a_participant_folder_is_its_trials_only(runs: Path) -> None:
    done = run_cli("review", runs / "demo" / "P01", cwd=runs, columns=WIDE)
    assert done.returncode == 0, done.stderr
    rows = [row for row in table_rows(done.stdout) if len(row) == len(folder_columns(DEFAULT_MEASURES))]
    assert [(row[1], row[2]) for row in rows] == [("P01", "1"), ("P01", "2"), ("P01", "3")]
    assert "unfinished" not in done.stdout


def test_the_trials_table_exports_the_summaries_values(runs: Path, tmp_path: Path) -> None:
    csv, parquet = tmp_path / "trials.csv", tmp_path / "trials.parquet"
    done = run_cli("review", runs, "--csv", csv, "--parquet", parquet, cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    # round_trip: pandas' default float parser may miss the last bit of a written float.
    for table in (pd.read_csv(csv, float_precision="round_trip"), pd.read_parquet(parquet)):
        assert len(table) == 6
        assert list(zip(table["participant"], table["trial"], strict=True)) == [
            (p, t) for p in ("P01", "P02") for t in (1, 2, 3)]
        for record in table.to_dict("records"):
            summary = open_trial(Path(record["file"])).summary
            lanes = summary["lanes"]
            assert record["outcome"] == summary["outcome"]
            assert record["start_delay"] == summary["start_delay"]
            assert record["crossing_time"] == summary["crossing_time"]
            achieved = summary["accepted_gap"]["achieved"]  # None for an open-ended gap
            assert (pd.isna(record["accepted_gap_achieved"]) if achieved is None
                    else record["accepted_gap_achieved"] == achieved)
            spare = [lane["time_to_spare"] for lane in lanes if lane["time_to_spare"] is not None]
            assert record["time_to_spare"] == min(spare)
            assert record["min_distance"] == min(lane["min_distance"]["value"] for lane in lanes)
            for lane in lanes:
                assert record[f"min_distance.{lane['lane']}"] == lane["min_distance"]["value"]
                assert record[f"min_distance_vehicle.{lane['lane']}"] == lane["min_distance"]["vehicle"]
            assert record["sumo_collisions"] == len(summary["sumo_collisions"])
            assert record["decision"] == summary["decision"]["t"]
            errors = [lane["max_timing_error"] for lane in lanes]
            assert record["max_timing_error"] == max(errors)
            for lane, error in zip(lanes, errors, strict=True):
                assert record[f"max_timing_error.{lane['lane']}"] == error
        # Every measure a protocol may list is in the table, whatever `measures:` says.
        for measure in get_args(MeasureName):
            assert any(column == measure or column.startswith((f"{measure}_", f"{measure}."))
                       for column in table.columns), measure


def test_the_trials_table_never_overwrites_a_file(runs: Path, tmp_path: Path) -> None:
    existing = tmp_path / "trials.csv"
    existing.write_text("keep me\n")
    done = run_cli("review", runs, "--csv", existing, cwd=tmp_path)
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == [
        f"bikesim: error: {existing}: --csv: already exists; bikesim never overwrites it"]
    assert existing.read_text() == "keep me\n"
    assert done.stdout == ""


def test_a_folder_without_trials_and_folder_only_options(runs: Path, tmp_path: Path) -> None:
    empty = tmp_path / "empty"
    empty.mkdir()
    done = run_cli("review", empty, cwd=tmp_path)
    assert done.returncode == 2
    assert done.stderr.strip() == f"bikesim: error: {empty}: holds no finished trial files (trial-*.mcap)"
    for option, value in (("--plot", tmp_path / "trial.png"), ("--export", tmp_path / "tables")):
        done = run_cli("review", runs, option, value, cwd=tmp_path)
        assert done.returncode == 2
        assert done.stderr.strip() == f"bikesim: error: {runs}: {option} takes one trial file, not a folder"
        assert not Path(value).exists()
