"""The run-out after a trial whose frames are not kept steps SUMO in one call through the
stretches where no vehicle is read, and measures exactly what it measures stepping one
SUMO step at a time: the same SUMO steps, the same arrivals and passes, the same results."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from bikesim.protocol.load import load_experiment
from bikesim.session.trial import run_trial
from bikesim.sim.component import TrialContext
from bikesim.traffic.component import GapControlledTraffic

ROOT = Path(__file__).resolve().parents[2]
RUN_UNREAD = GapControlledTraffic._run_unread
FINISH = GapControlledTraffic.finish


def unrecorded_trial(experiment: str, monkeypatch: pytest.MonkeyPatch, *, skips: bool
                     ) -> tuple[dict[str, Any], int, list[tuple[str, int, dict[str, Any]]], int, int]:
    """(summary, SUMO steps, every event, the run-out's SUMO steps, and how many of those
    were stepped through in one call) of ``experiment``'s first trial with no file;
    ``skips``: as the run-out does, or one SUMO step at a time."""
    loaded = load_experiment(ROOT / "experiments" / experiment)
    skipped: list[int] = []

    def counted(self: GapControlledTraffic, stamp: int, limit_ns: int) -> int:
        if not skips:
            return stamp
        reached = RUN_UNREAD(self, stamp, limit_ns)
        skipped.append((reached - stamp) // self.simulation.step_ns)
        return reached

    events: list[tuple[str, int, dict[str, Any]]] = []
    run_out: list[int] = []

    def kept_events(self: GapControlledTraffic, ctx: TrialContext, end_tick: int) -> None:
        before = self.steps_taken
        FINISH(self, ctx, end_tick)
        run_out.append(self.steps_taken - before)
        events.extend((event.kind, event.stamp_ns, event.data) for event in ctx.events.events)

    monkeypatch.setattr(GapControlledTraffic, "_run_unread", counted)
    monkeypatch.setattr(GapControlledTraffic, "finish", kept_events)
    result = run_trial(loaded, loaded.trials[0], loaded.experiment.participants[0], None)
    assert result.error is None
    return result.summary, result.sumo_steps, events, run_out[0], sum(skipped)


@pytest.mark.parametrize("experiment", ["critical-gap-recovery.yaml", "two-lane-opposing.yaml"])
def test_a_run_out_stepped_through_unread_stretches_measures_what_stepping_one_by_one_does(
        experiment: str, monkeypatch: pytest.MonkeyPatch) -> None:
    stepped = unrecorded_trial(experiment, monkeypatch, skips=False)
    skipped = unrecorded_trial(experiment, monkeypatch, skips=True)
    summary, steps, events, run_out, _none = stepped
    assert skipped[:4] == (summary, steps, events, run_out)
    assert any(kind == "vehicle_pass" for kind, _stamp, _data in events)
    # A good part of the run-out reads nothing: those steps are the calls saved.
    assert skipped[4] > run_out // 4
