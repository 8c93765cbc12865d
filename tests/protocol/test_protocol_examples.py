"""The example studies validate and run end to end with ``bikesim run``, and their synthetic
riders do what the protocols say of them.

- gap choice on one lane (Plumert et al. 2004 style): a critical gap of 3.5 s, the gap
  the Hank simulator's riders chose on average, lets every shorter first gap go and
  takes 3.5 s and longer;
- aligned and rolling gap pairs on two lanes (Grechkin et al. 2013 style): the pair
  opens both gaps together, or the far one 1 s later, in the participant's row of a
  Williams (1949) square;
- gap acceptance from rest on the motorcycle, the traffic speed blocked and the blocks
  counterbalanced.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from bikesim.protocol.design import latin_square
from bikesim.protocol.load import LoadedExperiment, load_experiment
from bikesim.record.mcap import read_trial
from tests.conftest import ROOT, run_cli

EXAMPLES = ("gap-choice-single-lane", "two-lane-opposing", "motorcycle-lane-change")


def run_example(name: str, participant: str, tmp_path: Path) -> tuple[LoadedExperiment, list[dict[str, Any]]]:
    """``bikesim validate`` and ``bikesim run`` of an example; the loaded experiment and the
    summaries of the participant's trial files, in order."""
    path = ROOT / "experiments" / f"{name}.yaml"
    checked = run_cli("validate", path, cwd=tmp_path)
    assert checked.returncode == 0, checked.stderr
    assert f"ok — experiment {name}" in checked.stdout
    out = tmp_path / "out"
    result = run_cli("run", path, "--participant", participant, "--out", out, cwd=tmp_path, timeout=600)
    assert result.returncode == 0, result.stderr
    loaded = load_experiment(path)
    plans = loaded.trials_for(participant)
    folder = out / name / participant
    files = sorted(folder.glob("trial-*.mcap"))
    assert [f.name for f in files] == [f"trial-{plan.index:03d}.mcap" for plan in plans]
    summaries = []
    for file, plan in zip(files, plans, strict=True):
        trial = read_trial(file)
        assert trial.metadata["trial"]["trial_index"] == str(plan.index)
        summaries.append(trial.topic("/trial/summary")[0][1])
    protocol = loaded.protocol
    assert protocol is not None
    for summary in summaries:
        for measure in protocol.measures:
            # A measure is the trial's, or every lane's.
            assert measure in summary or all(measure in lane for lane in summary["lanes"]), measure
    return loaded, summaries


def test_gap_choice_on_one_lane_takes_the_gaps_of_3_5_s_and_longer(tmp_path: Path) -> None:
    loaded, summaries = run_example("gap-choice-single-lane", "P01", tmp_path)
    plans = loaded.trials_for("P01")
    assert len(plans) == 18
    critical = loaded.experiment.rider.critical_gap
    assert critical == 3.5
    for plan, summary in zip(plans, summaries, strict=True):
        assert summary["outcome"] == "cleared", (plan.index, summary["reason"])
        accepted = summary["accepted_gap"]
        assert accepted["kind"] == "gap"
        if plan.block == "practice":
            assert (accepted["index"], accepted["designed"]) == (2, 6.0)
            continue
        first = dict(plan.factors)["gap"]
        if first >= critical:
            assert (accepted["index"], accepted["designed"]) == (0, first), plan.index
        else:
            # The first gap let go; the one taken is 3.5 s or longer, or the open road.
            assert accepted["index"] > 0, plan.index
            assert accepted["designed"] is None or accepted["designed"] >= critical, plan.index
    taken = [s["accepted_gap"]["designed"] for s in summaries[2:] if s["accepted_gap"]["designed"]]
    assert min(taken) == 3.5


def test_two_lanes_run_the_williams_row_of_the_participant(tmp_path: Path) -> None:
    loaded, summaries = run_example("two-lane-opposing", "P02", tmp_path)
    plans = loaded.trials_for("P02")
    assert [plan.block for plan in plans] == ["practice"] + ["test"] * 4
    # Conditions in factorial order, pair slowest: aligned 4, aligned 5, rolling 4, rolling 5.
    assert [plan.condition for plan in plans[1:]] == list(latin_square(4)[1])
    for plan, summary in zip(plans[1:], summaries[1:], strict=True):
        levels = dict(plan.factors)
        near, far = summary["lanes"]
        designed_far = far["gaps"]["designed"]
        assert designed_far[2] == levels["gap"] and near["gaps"]["designed"][2] == levels["gap"]
        accepted = summary["accepted_gap"]
        if levels["pair"] == "aligned":
            # Both targets open together: the gap presented is the target itself.
            assert (accepted["index"], accepted["designed"]) == (2, levels["gap"])
        elif levels["gap"] == 5.0:
            # The far gap opens 1 s later; then 4 s remain in the near lane, enough.
            assert (accepted["index"], accepted["designed"]) == (2, 5.0)
            assert summary["start_delay"] > 1.0
        else:
            assert accepted["index"] != 2  # 3 s left when the far gap opens: let go


def test_the_motorcycle_study_counterbalances_its_speed_blocks(tmp_path: Path) -> None:
    loaded, summaries = run_example("motorcycle-lane-change", "P02", tmp_path)
    first = [plan.block for plan in loaded.trials_for("P01")]
    second = [plan.block for plan in loaded.trials_for("P02")]
    assert first == ["practice", "slow", "slow", "fast", "fast"]
    assert second == ["practice", "fast", "fast", "slow", "slow"]
    assert loaded.vehicle_for("P02").rider_mass == 84.0
    assert loaded.for_participant("P02").motorcycle is not None
    for plan, summary in zip(loaded.trials_for("P02"), summaries, strict=True):
        levels = dict(plan.factors)
        assert [lane["speed"] for lane in summary["lanes"]] == [levels["speed"]] * 2
        accepted = summary["accepted_gap"]
        if levels["gap"] > loaded.experiment.rider.critical_gap:
            assert (accepted["index"], accepted["designed"]) == (2, levels["gap"])
        else:
            assert accepted["index"] != 2


@pytest.mark.parametrize("name", EXAMPLES)
def test_each_example_protocol_file_names_its_sources_and_schema(name: str) -> None:
    text = (ROOT / "protocols" / f"{name}.yaml").read_text(encoding="utf-8")
    assert text.splitlines()[0] == "# yaml-language-server: $schema=../docs/schema/protocol.schema.json"
    source = {"gap-choice-single-lane": "Plumert", "two-lane-opposing": "Grechkin",
              "motorcycle-lane-change": "Arioui"}[name]
    assert source in text
