"""The results tables' plan cells and measure columns, from a trial's metadata: a plan's
metadata reads back as the plan's columns, and a file written before trial files recorded
their plan and measures prints the default measures and no block."""

from __future__ import annotations

from typing import get_args

from bikesim.protocol.planning import PLAN_COLUMNS, TrialPlan, plan_columns
from bikesim.protocol.protocol import DEFAULT_MEASURES, MeasureName
from bikesim.review.tables import (
    MEASURE_CELLS,
    file_measures,
    folder_measures,
    plan_cells,
    result_columns,
)


def test_every_measure_a_protocol_may_list_has_a_column() -> None:
    assert set(MEASURE_CELLS) == set(get_args(MeasureName))
    headers = [header for header, _cell in MEASURE_CELLS.values()]
    assert len(set(headers)) == len(headers)


def test_a_plans_metadata_reads_back_as_its_columns() -> None:
    plan = TrialPlan(7, (), 10.0, block="test", block_kind="test", block_index=2, block_trial=5,
                     condition=3, repetition=2, factors=(("gap", 4.5), ("speed", "fast")))
    metadata = plan.metadata()
    assert all(isinstance(value, str) for value in metadata.values())
    record = plan.record()
    assert plan_columns(metadata) == {**{key: record[key] for key in PLAN_COLUMNS},
                                      "factor.gap": 4.5, "factor.speed": "fast"}
    assert plan_cells(metadata) == ["test: 5, rep 2", "gap=4.5, speed=fast"]


def test_a_file_without_plan_or_measures_prints_the_defaults_and_no_block() -> None:
    old = {"experiment": "demo", "participant": "P01", "trial_index": "1"}
    assert file_measures(old) == DEFAULT_MEASURES
    assert plan_cells(old) == ["—", "—"]
    assert plan_columns(old) == dict.fromkeys(PLAN_COLUMNS)


def test_a_folder_prints_every_measure_its_files_list_in_first_seen_order() -> None:
    first = {"measures": '["outcome", "start_moving"]'}
    second = {"measures": '["decision", "outcome"]'}
    assert folder_measures([first, second]) == ["outcome", "start_moving", "decision"]
    assert result_columns(["decision", "max_timing_error", "outcome"]) == (
        "trial", "decision", "outcome", "max |achieved−designed|", "block: trial, repetition",
        "factors")
