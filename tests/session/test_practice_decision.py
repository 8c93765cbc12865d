"""The practice criterion's decision from session.jsonl: the first trial that completes
``cleared_in_a_row`` cleared trials in a row, whatever aborted attempts and re-runs the log
holds before each trial's last end."""

from __future__ import annotations

from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bikesim.protocol.planning import TrialPlan
from bikesim.protocol.protocol import BlockSettings, PracticeCriterion, ProtocolSettings
from bikesim.record.session import SessionLog
from bikesim.session.rest import practice_skips

FINISHED = ("cleared", "timeout", "collision")


def _plans(count: int) -> list[TrialPlan]:
    return [TrialPlan(index=n, designs=(), timeout=10.0, block="warm", block_kind="practice",
                      block_trial=n) for n in range(1, count + 1)]


def _met_at(outcomes: list[str], in_a_row: int) -> int | None:
    """The definition, by a sliding window: the first trial number whose window of the
    last ``in_a_row`` outcomes is all ``cleared``."""
    for end in range(in_a_row, len(outcomes) + 1):
        if outcomes[end - in_a_row:end] == ["cleared"] * in_a_row:
            return end
    return None


@settings(max_examples=60, deadline=None)
@given(outcomes=st.lists(st.sampled_from(FINISHED), min_size=1, max_size=12),
       in_a_row=st.integers(1, 4), aborted_first=st.lists(st.booleans(), min_size=12, max_size=12))
def test_the_decision_is_the_first_run_of_cleared_trials(
        tmp_path_factory: pytest.TempPathFactory, outcomes: list[str], in_a_row: int,
        aborted_first: list[bool]) -> None:
    folder = tmp_path_factory.mktemp("log")
    count = len(outcomes) + 2  # trials beyond those that ran stay to be decided
    in_a_row = min(in_a_row, count)
    protocol = ProtocolSettings(blocks=[BlockSettings(
        name="warm", kind="practice",
        until=PracticeCriterion(cleared_in_a_row=in_a_row, max_trials=count))])
    log = SessionLog(folder / "session.jsonl")
    met = _met_at(outcomes, in_a_row)
    ran = outcomes if met is None else outcomes[:met]
    for number, outcome in enumerate(ran, start=1):
        if aborted_first[number - 1]:
            # An attempt aborted and run again: only the trial's last end counts.
            log.append("trial_start", trial=number)
            log.append("trial_end", trial=number, outcome="aborted")
            log.append("trial_failed", trial=number)
        log.append("trial_start", trial=number)
        log.append("trial_end", trial=number, outcome=outcome)
    skips = practice_skips(protocol, _plans(count), log.path)
    if met is None:
        assert skips == {}
    else:
        assert skips == {later: met for later in range(met + 1, count + 1)}


def test_an_unfinished_trial_decides_nothing_yet(tmp_path: Path) -> None:
    protocol = ProtocolSettings(blocks=[BlockSettings(
        name="warm", kind="practice", until=PracticeCriterion(cleared_in_a_row=2, max_trials=5))])
    log = SessionLog(tmp_path / "session.jsonl")
    log.append("trial_end", trial=1, outcome="cleared")
    log.append("trial_start", trial=2)  # killed in flight
    log.append("trial_end", trial=3, outcome="cleared")  # cannot happen, but must not count
    assert practice_skips(protocol, _plans(5), log.path) == {}
    log.append("trial_end", trial=2, outcome="cleared")
    assert practice_skips(protocol, _plans(5), log.path) == {3: 2, 4: 2, 5: 2}
