"""The summary in a trial file is what its events say: recomputed from ``/trial/events``
alone it is the stored ``/trial/summary`` and what ``bikesim run`` printed. ``bikesim
review`` prints each lane's closest approach and the collisions."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import orjson
import pytest

from bikesim.foundation.measures import compute_measures
from bikesim.protocol.load import load_experiment
from bikesim.review import open_trial
from bikesim.review.tables import file_measures, result_row
from tests.cli.test_run_review import WIDE, table_rows
from tests.conftest import DEMO, run_cli
from tests.review.trials import colliding_experiment

OUTCOMES = {"cleared", "collision", "timeout", "aborted"}



def run(experiment: Path, out: Path) -> tuple[Path, list[list[str]]]:
    """``bikesim run``: the participant folder and the printed results rows."""
    done = run_cli("run", experiment, "--out", out, cwd=out, columns=WIDE)
    assert done.returncode == 0, done.stderr
    rows = [row for row in table_rows(done.stdout) if len(row) > 1 and row[1] in OUTCOMES]
    return out / load_experiment(experiment).experiment.name / "P01", rows


@pytest.fixture(scope="module", params=["demo", "colliding"])
def demo_run(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory,
             ) -> tuple[Path, Path, list[list[str]]]:
    """The demo, and a trial that ends in a collision, run by ``bikesim run``."""
    out = tmp_path_factory.mktemp("runs")
    experiment = DEMO
    if request.param == "colliding":
        experiment = colliding_experiment(out)
    return (experiment, *run(experiment, out))


def test_measures_recomputed_from_the_files_events_are_its_summary_and_the_printed_row(
        demo_run: tuple[Path, Path, list[list[str]]]) -> None:
    experiment, folder, printed = demo_run
    loaded = load_experiment(experiment)
    assert [row[0] for row in printed] == [str(plan.index) for plan in loaded.trials]
    for plan, row in zip(loaded.trials, printed, strict=True):
        view = open_trial(folder / f"trial-{plan.index:03d}.mcap")
        # The file carries the designs the measures need, as the experiment plans them.
        assert orjson.loads(view.metadata["designs"]) == orjson.loads(orjson.dumps(
            [dataclasses.asdict(design) for design in plan.designs]))
        # The outcome and the trial's end are the last phase change among the events.
        last_phase = [event for event in view.events if event["kind"] == "phase"][-1]
        assert last_phase["phase"] == view.metadata["outcome"]
        recomputed = compute_measures(view.events, plan.designs, last_phase["phase"],
                                      view.summary["reason"], last_phase["t"])
        assert recomputed == view.summary
        assert result_row(plan.index, recomputed, view.metadata, file_measures(view.metadata)) == row


def test_review_prints_each_lanes_closest_approach_and_the_collisions(
        demo_run: tuple[Path, Path, list[list[str]]]) -> None:
    experiment, folder, _printed = demo_run
    collisions = 0
    for path in sorted(folder.glob("trial-*.mcap")):
        done = run_cli("review", path, columns=WIDE)
        assert done.returncode == 0, done.stderr
        rows = table_rows(done.stdout)
        summary = open_trial(path).summary
        for lane in summary["lanes"]:
            distance, ttc = lane["min_distance"], lane["min_ttc"]
            expected = [lane["lane"], f"{distance['value']:.3f} m", f"{distance['t']:.2f} s",
                        distance["vehicle"]]
            expected += (["—"] * 3 if ttc is None
                         else [f"{ttc['value']:.3f} s", f"{ttc['t']:.2f} s", ttc["vehicle"]])
            assert expected in rows, (path, lane["lane"])
        found = ([("bikesim", c) for c in summary["collisions"]]
                 + [("SUMO", c) for c in summary["sumo_collisions"]])
        for source, collision in found:
            assert [f"{collision['t']:.3f} s", source, collision["vehicle"],
                    collision["lane"]] in [row[:4] for row in rows], (path, collision)
        if not found:
            assert "collisions: none" in done.stdout
        collisions += len(summary["collisions"])
    if experiment != DEMO:
        assert collisions == 1  # the colliding trial's collision is bikesim's own
