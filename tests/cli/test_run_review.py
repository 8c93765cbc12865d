"""``bikesim validate``, ``run`` and ``review`` end to end on real files."""

from __future__ import annotations

from pathlib import Path

import orjson

from bikesim.record.mcap import iter_raw_messages, read_trial
from bikesim.review.tables import file_measures, result_row
from bikesim.review.trial import open_trial
from tests.conftest import DEMO, run_cli

WIDE = 400
"""Columns of a terminal on which a results table of two lanes does not wrap."""


def table_rows(stdout: str) -> list[list[str]]:
    """The cells of rich's table rows in ``stdout`` (lines framed by │)."""
    return [[cell.strip() for cell in line.strip().strip("│").split("│")]
            for line in stdout.splitlines() if line.strip().startswith("│")]


def test_validate_checks_without_running_or_writing(tmp_path: Path) -> None:
    result = run_cli("validate", DEMO, cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert "ok" in result.stdout and "3 trials" in result.stdout
    assert list(tmp_path.iterdir()) == []


def test_run_writes_one_file_per_trial_and_review_reads_the_same_measures_back(tmp_path: Path) -> None:
    out = tmp_path / "runs"
    result = run_cli("run", DEMO, "--participant", "P02", "--out", out, cwd=tmp_path,
                     columns=WIDE)
    assert result.returncode == 0, result.stderr
    folder = out / "demo" / "P02"
    files = sorted(p.name for p in folder.iterdir())
    assert files == ["session.jsonl", "trial-001.mcap", "trial-002.mcap", "trial-003.mcap"]
    run_rows = [row for row in table_rows(result.stdout) if row[1] in {"cleared", "collision",
                                                                        "timeout", "aborted"}]
    assert [row[0] for row in run_rows] == ["1", "2", "3"]
    for index, row in enumerate(run_rows, start=1):
        trial_path = folder / f"trial-{index:03d}.mcap"
        # The printed row is exactly the row made from the file's summary.
        summary = read_trial(trial_path).topic("/trial/summary")[0][1]
        metadata = open_trial(trial_path).metadata
        assert row == result_row(index, summary, metadata, file_measures(metadata))
        review = run_cli("review", trial_path, cwd=tmp_path, columns=WIDE)
        assert review.returncode == 0, review.stderr
        assert row in table_rows(review.stdout)
        assert "vehicle_arrive" in review.stdout and "lane_exit" in review.stdout
    session = [orjson.loads(line) for line in (folder / "session.jsonl").read_text().splitlines()]
    assert [entry["event"] for entry in session] == [
        "session_start", "trial_start", "trial_end", "trial_start", "trial_end", "trial_start",
        "trial_end"]
    assert session[0]["seed"] == 20041243 and session[0]["participant"] == "P02"
    assert [entry["outcome"] for entry in session if entry["event"] == "trial_end"] == [
        row[1] for row in run_rows]


def test_two_runs_of_the_same_experiment_write_identical_messages(tmp_path: Path) -> None:
    """Determinism across processes: topic, log_time and data of every message."""
    for name in ("first", "second"):
        result = run_cli("run", DEMO, "--out", tmp_path / name, cwd=tmp_path)
        assert result.returncode == 0, result.stderr
    for index in (1, 2, 3):
        relative = Path("demo") / "P01" / f"trial-{index:03d}.mcap"
        first = list(iter_raw_messages(tmp_path / "first" / relative))
        second = list(iter_raw_messages(tmp_path / "second" / relative))
        assert first and first == second
