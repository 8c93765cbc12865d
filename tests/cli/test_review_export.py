"""``bikesim review TRIAL --export DIR``: one table per channel, the file's data exactly,
and never over an existing file."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import orjson
import pandas as pd
import pytest

from bikesim.review import open_trial
from bikesim.review.export import table_name
from tests.conftest import run_cli
from tests.review.trials import DEMO_LEANING, run_trials

NAMES = ["bike_state", "rider_input", "traffic_vehicles", "trial_events", "trial_summary"]


@pytest.fixture(scope="module")
def trial(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return run_trials(DEMO_LEANING, tmp_path_factory.mktemp("leaning"))[1][0]


def same(a: object, b: object) -> bool:
    """Equal, taking the empty cells of a CSV or Parquet file (NaN, None) as one."""
    if a is None or (isinstance(a, float) and np.isnan(a)):
        return b is None or (isinstance(b, float) and np.isnan(b))
    return a == b


@pytest.mark.parametrize("fmt", ["parquet", "csv"])
def test_every_channel_is_written_as_its_table(trial: Path, tmp_path: Path, fmt: str) -> None:
    folder = tmp_path / "tables"
    done = run_cli("review", trial, "--export", folder, "--format", fmt, cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    view = open_trial(trial)
    assert set(NAMES) <= {table_name(topic) for topic in view.topics}
    assert sorted(p.name for p in folder.iterdir()) == sorted(f"{table_name(topic)}.{fmt}"
                                                              for topic in view.topics)
    for topic in view.topics:
        path = folder / f"{table_name(topic)}.{fmt}"
        # round_trip: pandas' default float parser may miss the last bit of a written float.
        written = (pd.read_parquet(path) if fmt == "parquet"
                   else pd.read_csv(path, float_precision="round_trip"))
        table = view.table(topic)
        assert list(written.columns) == list(table.columns), topic
        assert len(written) == len(table), topic
        for column in table.columns:
            for mine, theirs in zip(table[column], written[column], strict=True):
                if isinstance(mine, dict | list):
                    # Nested values (the summary's lanes, …) are JSON text.
                    assert orjson.loads(theirs) == mine, (topic, column)
                elif isinstance(mine, bool | np.bool_) and fmt == "csv":
                    assert str(theirs) == str(mine), (topic, column)
                elif mine == "" and fmt == "csv":
                    assert same(None, theirs)  # CSV has no empty text apart from an empty cell
                else:
                    assert same(mine, theirs), (topic, column, mine, theirs)
    assert f"exported {len(view.topics)} tables to {folder}" in done.stdout


def test_export_refuses_to_overwrite_and_writes_nothing(trial: Path, tmp_path: Path) -> None:
    folder = tmp_path / "tables"
    folder.mkdir()
    existing = folder / "trial_events.csv"
    existing.write_text("keep me\n")
    done = run_cli("review", trial, "--export", folder, "--format", "csv", cwd=tmp_path)
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == [
        f"bikesim: error: {existing}: --export: already exists; bikesim never overwrites it"]
    assert "Traceback" not in done.stderr
    assert done.stdout == ""  # refused before the review was printed
    assert [p.name for p in folder.iterdir()] == ["trial_events.csv"]
    assert existing.read_text() == "keep me\n"
    # Into another format the same folder is fine.
    again = run_cli("review", trial, "--export", folder, cwd=tmp_path)
    assert again.returncode == 0, again.stderr
    assert len(list(folder.glob("*.parquet"))) == len(open_trial(trial).topics)


def test_a_bad_format_and_a_format_without_export_are_one_line_errors(trial: Path, tmp_path: Path) -> None:
    done = run_cli("review", trial, "--export", tmp_path / "t", "--format", "xlsx", cwd=tmp_path)
    assert done.returncode == 2
    assert done.stderr.strip() == "bikesim: error: --format: 'xlsx': must be one of parquet, csv"
    done = run_cli("review", trial, "--format", "csv", cwd=tmp_path)
    assert done.returncode == 2
    assert done.stderr.strip() == "bikesim: error: --format: 'csv': goes with --export"
    assert not (tmp_path / "t").exists()
