"""One gap, one number: a two-lane trial's accepted gap has the same number, counted from 1,
in the printed results table, ``review DIR``, ``review --csv``, a batch's ``results.parquet``
and the plot's title, and the vehicle that closes gap k is the lane's vehicle k + 1."""

from __future__ import annotations

import re
from pathlib import Path

import pandas as pd

from bikesim.protocol.protocol import DEFAULT_MEASURES
from bikesim.review import open_trial
from bikesim.review.plot import trial_figure
from bikesim.review.tables import folder_columns, result_columns
from tests.cli.test_run_review import WIDE, table_rows
from tests.conftest import TWO_LANE_STREET, run_cli

# The demo's first trial on its two-lane street; one synthetic rider of a 3.5 s critical gap
# lets the near lane's 1.5 and 2.5 s gaps go, so the gap it takes is not the lane's first.
EXPERIMENT = f"""
name: numbers
seed: 11
traffic: {{scenario: "{TWO_LANE_STREET}"}}
rider: {{critical_gap: 3.5, reaction_time: 0.6, pedal_torque: 40.0}}
participants: [P01]
population:
  groups:
    - {{name: adults, share: 1.0, critical_gap: 3.5, start_delay: 0.8, pedal_torque: 45.0}}
trials:
  - lanes:
      near: {{lag: 2.0, gaps: [1.5, 2.5, 4.0, 2.0], speed: 11.2}}
      far: {{lag: 4.0, gaps: [2.0, 6.0, 3.0], speed: 11.2}}
"""
GAP = re.compile(r"\bgap (\d+)\b")


def gap_number(text: str) -> int:
    [number] = GAP.findall(text)
    return int(number)


def test_the_accepted_gap_has_one_number_in_every_table_file_and_plot(tmp_path: Path) -> None:
    experiment = tmp_path / "numbers.yaml"
    experiment.write_text(EXPERIMENT)
    batch = tmp_path / "batch"
    done = run_cli("batch", experiment, "--participants", "1", "--mcap", "all", "--out", batch)
    assert done.returncode == 0, done.stderr
    # One of each, in the singular.
    assert "numbers: 1 participant, 1 trial; 0 finished earlier, 1 to run on 1 local worker" in done.stderr
    assert "ran 1 participant (1 trial: " in done.stdout
    results = pd.read_parquet(batch / "results.parquet")
    [file] = results["file"]
    path = batch / file
    summary = open_trial(path).summary
    accepted = summary["accepted_gap"]
    assert accepted["kind"] == "gap" and accepted["index"] >= 1, accepted  # 0- and 1-based differ
    number = accepted["index"] + 1  # the file's index counts from 0; people count from 1

    [parquet] = results["accepted_gap_number"]
    assert parquet == number
    csv = tmp_path / "trials.csv"
    reviewed = run_cli("review", path, "--csv", csv, columns=WIDE)
    assert reviewed.returncode == 0, reviewed.stderr
    [row] = [row for row in table_rows(reviewed.stdout)
             if len(row) == len(result_columns()) and row[0] == "1"]
    assert gap_number(row[2]) == number
    assert row[2].startswith(f"{accepted['lane']} gap {number} ")
    # The events table names each vehicle by its id, not by the file's index from 0.
    assert f"vehicle={accepted['lane']}.{number + 1:03d}" in reviewed.stdout
    assert not re.search(r"\bindex=", reviewed.stdout)
    [from_csv] = pd.read_csv(csv)["accepted_gap_number"]
    assert from_csv == number
    folder = run_cli("review", batch / "trials", columns=WIDE)
    assert folder.returncode == 0, folder.stderr
    [folder_row] = [row for row in table_rows(folder.stdout)
                    if len(row) == len(folder_columns(DEFAULT_MEASURES))]
    assert gap_number(folder_row[4]) == number
    figure = trial_figure(open_trial(path))
    title = figure.get_suptitle()
    assert f"accepted {accepted['lane']} gap {number} " in title and gap_number(title) == number

    # Gap k opens when the lane's vehicle k has passed and closes when vehicle k + 1 arrives,
    # and SUMO's ids carry the same numbers.
    arrive = [event for event in open_trial(path).events
              if event["kind"] == "vehicle_arrive" and event["lane"] == accepted["lane"]]
    arrivals = {event["index"]: event["vehicle"] for event in arrive}
    assert arrivals[accepted["trailing_vehicle"]] == f"{accepted['lane']}.{number + 1:03d}"
    assert arrivals[accepted["lead_vehicle"]] == f"{accepted['lane']}.{number:03d}"
    # The plot labels each vehicle block it shows with that number.
    shown = {str(event["index"] + 1) for event in arrive if event["t"] < figure.axes[0].get_xlim()[1]}
    assert len(shown) >= number + 1
    assert shown <= {text.get_text() for text in figure.axes[0].texts}
