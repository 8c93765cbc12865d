"""Bad protocols reach the user as one line naming file, line, field and value, exit code 2,
and nothing is written; ``bikesim run``, ``validate`` and ``plan`` alike.

Expected lines are found in the text written, never taken from the code under test.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import pytest

from tests.conftest import run_cli
from tests.protocol.test_bad_input import assert_one_line_error, line_with, run_and_validate
from tests.protocol.test_protocol_plans import FACTORIAL, LATIN, RULES, STREAM, experiment_text


@dataclass(frozen=True)
class Case:
    """An experiment (its protocol inline, or in ``protocol.yaml`` beside it) and the error."""

    protocol: str
    marker: str  # text on the line the error points at
    field: str
    value: str | None
    problem: str
    participants: str = "[P01, P02, P03, P04]"
    in_file: bool = False  # the protocol is its own file; the error names it
    csv: str | None = None  # gaps.csv beside the protocol


def swap(text: str, old: str, new: str) -> str:
    assert text.count(old) == 1, old
    return text.replace(old, new)


CASES = {
    "latin-square-over-the-wrong-count": Case(
        LATIN, "order: latin_square", "protocol.blocks[0].order.kind", "'latin_square'",
        "participants must come in multiples of 4; the experiment lists 3", participants="[P01, P02, P03]"),
    "latin-square-of-blocks-over-the-wrong-count": Case(
        STREAM + "block_order: latin_square\nblocks:\n"
        "  - {name: a, factors: {speed: [8.0], gap: [3.0]}}\n"
        "  - {name: b, factors: {speed: [7.0], gap: [3.0]}}\n"
        "  - {name: c, factors: {speed: [6.0], gap: [3.0]}}\n",
        "block_order: latin_square", "protocol.block_order.kind", "'latin_square'",
        "over the 3 test blocks has 6 rows"),
    "unknown-factor-in-the-stream-template": Case(
        swap(FACTORIAL, "gaps: [{factor: gap}, 2.0]", "gaps: [{factor: gap_size}, 2.0]"), "gap_size",
        "protocol.stream.lanes.near_1.gaps[0].factor", "'gap_size'",
        "unknown factor 'gap_size': block test's factors are speed, gap"),
    "unrealisable-stream-from-a-condition": Case(
        swap(swap(FACTORIAL, "gap: [2.0, 3.0, 4.0, 5.0]", "gap: [2.0, 3.0, 0.2, 5.0]"),
             "gaps: [{factor: gap}, 2.0]", "gaps: [{factor: gap}, 2.0], gap_definition: front_to_front"),
        "gaps: [{factor: gap}", "protocol.stream.lanes.near_1.gaps[0]", "0.2",
        "vehicles would overlap"),
    "speed-from-a-condition-above-the-limit": Case(
        swap(FACTORIAL, "speed: [6.0, 7.0, 8.0]", "speed: [6.0, 9.5, 8.0]"), "speed: {factor: speed}",
        "protocol.stream.lanes.near_1.speed", "9.5", "above the speed limit of lane near_1"),
    "wrong-type-from-a-condition": Case(
        swap(FACTORIAL, "gap: [2.0, 3.0, 4.0, 5.0]", "gap: [2.0, 3.0, wide, 5.0]"), "gaps: [{factor: gap}",
        "protocol.stream.lanes.near_1.gaps[0]", "'wide'", "(block test, condition speed=6.0, gap=wide)"),
    "csv-without-a-column-the-template-uses": Case(
        STREAM + "blocks:\n  - {name: test, conditions_file: gaps.csv}\n", "{factor: speed}",
        "stream.lanes.near_1.speed.factor", "'speed'",
        "unknown factor 'speed': block test's conditions file gaps.csv has the factors gap", in_file=True,
        csv="gap\n2.0\n3.0\n"),
    "csv-row-missing-a-cell": Case(
        STREAM + "blocks:\n  - {name: test, conditions_file: gaps.csv}\n", "8.0", "gap", None,
        "row has 1 cells, the header 2 columns (speed, gap); no value for gap", in_file=True,
        csv="speed,gap\n6.0,2.0\n8.0\n"),
    "csv-file-missing": Case(
        STREAM + "blocks:\n  - {name: test, conditions_file: nope.csv}\n", "conditions_file: nope.csv",
        "blocks[0].conditions_file", "'nope.csv'", "no such conditions file", in_file=True),
    "typo-key-in-a-protocol-file": Case(
        FACTORIAL.replace("    repetitions: 2\n", "    repetitons: 2\n"), "repetitons",
        "blocks[0].repetitons", None, "unknown key 'repetitons'; did you mean 'repetitions'?", in_file=True),
    "typo-key-in-the-stream-template": Case(
        swap(FACTORIAL, "{lag: 2.0, speed:", "{lagg: 2.0, speed:"), "lagg",
        "protocol.stream.lanes.near_1.lagg", None, "unknown key 'lagg'; did you mean 'lag'?"),
    "impossible-constraints": Case(
        FACTORIAL.replace("    order: random\n",
                          "    order: {kind: random, constraints: [{factor: speed, min_distance: 4}]}\n"),
        "order: {kind: random", "protocol.blocks[0].order.constraints", None,
        "8 trials of speed=6.0 do not fit 4 positions apart into 24 trials"),
    "constraint-on-an-unknown-factor": Case(
        FACTORIAL.replace("    order: random\n",
                          "    order: {kind: random, constraints: [{factor: lane, max_run: 2}]}\n"),
        "order: {kind: random", "protocol.blocks[0].order.constraints[0].factor", "'lane'",
        "not a factor of the block; its factors are speed, gap"),
    "constraints-on-a-fixed-order": Case(
        FACTORIAL.replace("    order: random\n", "    order: {kind: fixed, constraints: [{max_run: 2}]}\n"),
        "order: {kind: fixed", "protocol.blocks[0].order.constraints", None,
        "constraints restrict a random order, not a fixed one"),
    "a-table-cell-that-is-not-a-level": Case(
        STREAM + "blocks:\n  - name: test\n    factors: {speed: [6.0, 8.0], gap: [2.0, 3.0]}\n"
        "    conditions:\n      - {speed: 6.0, gap: 2.0}\n      - {speed: 7.0, gap: 3.0}\n",
        "{speed: 7.0, gap: 3.0}", "protocol.blocks[0].conditions[1].speed", "7.0",
        "not a level of factor speed; its levels are 6.0, 8.0"),
    "two-blocks-of-one-name": Case(
        STREAM + "blocks:\n  - {name: test, factors: {speed: [8.0], gap: [3.0]}}\n"
        "  - {name: test, factors: {speed: [7.0], gap: [3.0]}}\n", "{speed: [7.0]",
        "protocol.blocks[1].name", "'test'", "block 0 has this name already"),
    "a-block-without-a-stream": Case(
        "blocks:\n  - {name: test, factors: {speed: [8.0], gap: [3.0]}}\n", "- {name: test",
        "protocol.blocks[0]", None, "needs a stream template"),
    "a-condition-whose-stream-outlasts-the-end-timeout": Case(
        FACTORIAL + "end: {timeout: 5.0}\n", "gaps: [{factor: gap}", "protocol.stream.lanes.near_1.gaps[0]",
        "2.0", "vehicle 2 of lane near_1, which closes gap 1, passes its conflict point "),
    "an-end-timeout-shorter-than-a-sumo-step": Case(
        FACTORIAL + "end: {timeout: 1.0e-9}\n", "timeout: 1.0e-9", "protocol.end.timeout", "1e-09",
        "shorter than one SUMO step (traffic.step_length 0.01 s), in which no traffic is seen; allowed: "
        "at least "),
    "a-template-timeout-shorter-than-a-sumo-step": Case(
        swap(FACTORIAL, "stream:\n", "stream:\n  timeout: 0.001\n"), "timeout: 0.001",
        "protocol.stream.timeout", "0.001", "shorter than one SUMO step"),
    "drawn-gaps-that-outlast-the-timeout": Case(
        "stream:\n  lanes:\n    near_1:\n      lag: 2.0\n      speed: {factor: speed}\n"
        "      segments:\n        - background: {distribution: choice, values: [30.0], count: 3}\n"
        "blocks:\n  - {name: test, factors: {speed: [8.0]}}\n",
        "background:", "protocol.stream.lanes.near_1.segments[0].background", "30.0",
        "vehicle 3 of lane near_1, which closes gap 2, passes its conflict point "),
    "a-participant-the-bicycle-rules-cannot-place": Case(
        RULES, "id: P02", "participants[1]", "'P02'",
        "has no height [m], which rule 0 of the protocol's bicycle_by_participant tests (",
        participants="\n  - {id: P01, height: 1.3}\n  - {id: P02, age: 12}\n"),
    "a-break-after-an-unknown-block": Case(
        STREAM + "blocks:\n  - {name: test, factors: {speed: [8.0], gap: [3.0]}}\n"
        "breaks:\n  - {after_block: tset, seconds: 30}\n", "after_block: tset",
        "protocol.breaks[0].after_block", "'tset'", "unknown block; the protocol's blocks are test"),
    "a-break-of-seconds-and-until-go": Case(
        STREAM + "blocks:\n  - {name: test, factors: {speed: [8.0], gap: [3.0]}}\n"
        "breaks:\n  - {after_block: test, seconds: 30, until_go: true}\n", "after_block: test",
        "protocol.breaks[0]", None, "a break lasts either seconds or until_go: true; give exactly one"),
    "a-practice-criterion-on-a-test-block": Case(
        STREAM + "blocks:\n  - name: test\n    factors: {speed: [8.0], gap: [3.0]}\n"
        "    until: {cleared_in_a_row: 2, max_trials: 5}\n", "until:",
        "protocol.blocks[0].until", None, "only a practice block ends at a criterion"),
    "a-practice-criterion-beside-repetitions": Case(
        STREAM + "blocks:\n  - name: warm\n    kind: practice\n    factors: {speed: [8.0], gap: [3.0]}\n"
        "    repetitions: 3\n    until: {cleared_in_a_row: 2, max_trials: 5}\n", "repetitions: 3",
        "protocol.blocks[0].repetitions", "3", "an adaptive block (until) runs up to until.max_trials"),
    "a-practice-criterion-that-cannot-be-met": Case(
        STREAM + "blocks:\n  - name: warm\n    kind: practice\n    factors: {speed: [8.0], gap: [3.0]}\n"
        "    until: {cleared_in_a_row: 6, max_trials: 5}\n", "cleared_in_a_row: 6",
        "protocol.blocks[0].until.cleared_in_a_row", "6", "cannot be met within max_trials (5)"),
    "a-start-settle-out-of-range": Case(
        STREAM + "blocks:\n  - {name: test, factors: {speed: [8.0], gap: [3.0]}}\n"
        "start: {rule: stopped_at_kerb, settle: 75}\n", "settle: 75",
        "protocol.start.settle", "75", "less than or equal to 60"),
    "a-start-settle-below-zero": Case(
        STREAM + "blocks:\n  - {name: test, factors: {speed: [8.0], gap: [3.0]}}\n"
        "start: {rule: stopped_at_kerb, settle: -1}\n", "settle: -1",
        "protocol.start.settle", "-1", "greater than or equal to 0"),
    "an-unknown-start-rule": Case(
        STREAM + "blocks:\n  - {name: test, factors: {speed: [8.0], gap: [3.0]}}\n"
        "start: {rule: when_ready}\n", "rule: when_ready",
        "protocol.start.rule", "'when_ready'", "'stopped_at_kerb' or 'operator_go'"),
}


def write_case(case: Case, tmp_path: Path) -> tuple[Path, Path, str]:
    """The experiment file, the file the error must name, and that file's text."""
    experiment = tmp_path / "experiment.yaml"
    if case.in_file:
        protocol = tmp_path / "protocol.yaml"
        protocol.write_text(case.protocol, encoding="utf-8")
        experiment.write_text(experiment_text("protocol.yaml", participants=case.participants),
                              encoding="utf-8")
        if case.csv is not None:
            (tmp_path / "gaps.csv").write_text(case.csv, encoding="utf-8")
        if case.field == "gap":  # the CSV file's own error
            csv_path = tmp_path / "gaps.csv"
            return experiment, csv_path, csv_path.read_text(encoding="utf-8")
        return experiment, protocol, case.protocol
    text = experiment_text(case.protocol, participants=case.participants)
    experiment.write_text(text, encoding="utf-8")
    return experiment, experiment, text


@pytest.mark.parametrize("case", CASES.values(), ids=CASES.keys())
def test_a_bad_protocol_is_one_line_naming_file_line_field_and_value(case: Case, tmp_path: Path) -> None:
    experiment, named, text = write_case(case, tmp_path)
    expected = [f"{named}:{line_with(text, case.marker)}:", f": {case.field}: ", case.problem]
    if case.value is not None:
        expected.append(f": {case.value}: ")
    results = [*run_and_validate(experiment, tmp_path), ("plan", run_cli("plan", experiment, cwd=tmp_path))]
    for command, result in results:
        line = assert_one_line_error(result, *expected)
        assert line.startswith("bikesim: error: "), (command, line)


def test_a_condition_error_names_the_block_and_condition(tmp_path: Path) -> None:
    case = CASES["unrealisable-stream-from-a-condition"]
    experiment, _named, _text = write_case(case, tmp_path)
    result = run_cli("validate", experiment, cwd=tmp_path)
    assert_one_line_error(result, "(block test, condition speed=6.0, gap=0.2)",
                          "allowed: a headway of more than")


def test_a_missing_protocol_file_is_one_line(tmp_path: Path) -> None:
    text = experiment_text("protocols/no-such-protocol.yaml")
    experiment = tmp_path / "experiment.yaml"
    experiment.write_text(text, encoding="utf-8")
    for _command, result in run_and_validate(experiment, tmp_path):
        assert_one_line_error(result, f"{experiment}:{line_with(text, 'protocol:')}:", ": protocol: ",
                              "'protocols/no-such-protocol.yaml'", "no such protocol file")


@pytest.mark.parametrize("both", [True, False])
def test_trials_and_protocol_are_exactly_one(both: bool, tmp_path: Path) -> None:
    text = experiment_text(FACTORIAL)
    if both:
        text += "trials:\n  - lanes: {near_1: {lag: 2.0, gaps: [3.0], speed: 8.0}}\n"
        marker, field, problem = "protocol:", "protocol", "give either trials or protocol, not both"
    else:
        text = text[:text.index("protocol:")]
        marker, field, problem = "name: designs", "trials", "required field is missing"
    experiment = tmp_path / "experiment.yaml"
    experiment.write_text(text, encoding="utf-8")
    for _command, result in run_and_validate(experiment, tmp_path):
        assert_one_line_error(result, f"{experiment}:{line_with(text, marker)}:", f": {field}: ", problem)


def test_drawn_gaps_beyond_the_timeout_name_whose_draws_they_were(tmp_path: Path) -> None:
    case = CASES["drawn-gaps-that-outlast-the-timeout"]
    experiment, _named, _text = write_case(case, tmp_path)
    result = run_cli("validate", experiment, cwd=tmp_path)
    assert_one_line_error(result, "vehicle 3 of lane near_1, which closes gap 2",
                          "after the trial's timeout of 60 s",
                          "or a shorter stream (with the gaps drawn for participant P01) "
                          "(block test, condition speed=8.0)")
