"""The results row's ``max |achieved−designed|`` is taken over the designed lags and gaps
that were achieved, and says how many were not: a trial cut short by Ctrl-C, with real
processes, SUMO and MCAP files, never reached its last vehicles."""

from __future__ import annotations

import signal
from pathlib import Path
from typing import Any

from bikesim.record.mcap import read_trial
from bikesim.review.tables import result_columns
from tests.cli.test_run_resume import PACE, interrupt_in_trial, short_experiment
from tests.cli.test_run_review import WIDE, table_rows
from tests.conftest import run_cli

MAX_COLUMN = result_columns().index("max |achieved−designed|")
CELLS = len(result_columns())  # of a results row, for a study of the default measures


def expected_cell(summary: dict[str, Any]) -> tuple[str, int, int]:
    """The cell, from the definition: every lane's designed lag and gaps against the achieved
    ones present; and the counts of designed values and of those never achieved."""
    pairs = [(lane["lag"]["designed"], lane["lag"]["achieved"]) for lane in summary["lanes"]]
    pairs += [pair for lane in summary["lanes"]
              for pair in zip(lane["gaps"]["designed"], lane["gaps"]["achieved"], strict=True)]
    differences = [abs(achieved - designed) for designed, achieved in pairs if achieved is not None]
    missing = len(pairs) - len(differences)
    if not differences:
        return f"none of {len(pairs)} reached", len(pairs), missing
    largest = f"{max(differences) * 1e3:.3f} ms"
    return (largest if not missing else f"{largest} ({missing} of {len(pairs)} not reached)",
            len(pairs), missing)


def test_a_trial_cut_short_says_how_many_designed_arrivals_it_never_reached(tmp_path: Path) -> None:
    experiment, out = short_experiment(tmp_path), tmp_path / "runs"
    # Trial 1 (lag 1 s, gaps 1.5 and 4 s at 8 m/s: its third car arrives near 8 s) is stopped
    # about 1.2 wall seconds, 4.8 simulated, in: after the first arrivals, before the last.
    code = interrupt_in_trial(experiment, out, 1, 1.2, signal.SIGINT, tmp_path / "run.log")
    assert code == 130, (tmp_path / "run.log").read_text()
    path = out / "short" / "P01" / "trial-001.mcap"
    summary = read_trial(path).topic("/trial/summary")[0][1]
    assert summary["outcome"] == "aborted"
    cell, designed, missing = expected_cell(summary)
    assert 0 < missing < designed, (summary["duration"], PACE, cell)  # the case this is about
    done = run_cli("review", path, columns=WIDE)
    assert done.returncode == 0, done.stderr
    [row] = [row for row in table_rows(done.stdout) if len(row) == CELLS and row[0] == "1"]
    assert row[1] == "aborted"
    assert row[MAX_COLUMN] == cell
    assert f"({missing} of {designed} not reached)" in row[MAX_COLUMN]


def test_a_finished_trial_with_every_value_achieved_prints_the_bare_maximum(tmp_path: Path) -> None:
    experiment, out = short_experiment(tmp_path), tmp_path / "runs"
    done = run_cli("run", experiment, "--out", out, columns=WIDE)
    assert done.returncode == 0, done.stderr
    rows = [row for row in table_rows(done.stdout) if len(row) == CELLS]
    assert [row[0] for row in rows] == ["1", "2", "3"]
    for row in rows:
        summary = read_trial(out / "short" / "P01" / f"trial-{int(row[0]):03d}.mcap"
                             ).topic("/trial/summary")[0][1]
        cell, _, missing = expected_cell(summary)
        assert missing == 0 and row[MAX_COLUMN] == cell and cell.endswith(" ms"), row
