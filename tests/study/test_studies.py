"""Whole synthetic studies through the full lockstep simulation, analysed as a study would be.

Known truths go in (the populations of the experiment files), the analysis must get
them back: a critical gap per group, and the ordering of time to spare that Plumert,
Kearney & Cremer (2004) report. Each study is a real batch on two worker processes.
"""

from __future__ import annotations

import pandas as pd
import pytest

from bikesim.protocol.load import load_experiment
from bikesim.study import analysis
from bikesim.study.batch import BatchSpec, run_batch
from tests.conftest import ROOT


def batch(tmp_path_factory: pytest.TempPathFactory, name: str, participants: int) -> pd.DataFrame:
    out = tmp_path_factory.mktemp(name)
    report = run_batch(BatchSpec(ROOT / "experiments" / f"{name}.yaml", participants, "none", out),
                       workers=2)
    assert report.outcomes.get("error", 0) == 0
    return analysis.read_results(report.results)


@pytest.fixture(scope="module")
def recovery(tmp_path_factory: pytest.TempPathFactory) -> pd.DataFrame:
    return batch(tmp_path_factory, "critical-gap-recovery", 200)


def test_the_population_is_two_groups_of_100_with_the_declared_medians() -> None:
    loaded = load_experiment(ROOT / "experiments" / "critical-gap-recovery.yaml", population_size=200)
    groups = [person.group for person in loaded.people]
    assert groups.count("tc3.0") == groups.count("tc3.6") == 100
    population = loaded.experiment.population
    assert population is not None
    medians = {g.name: g.critical_gap.median for g in population.groups  # type: ignore[union-attr]
               if g.critical_gap is not None}
    assert medians == {"tc3.0": 3.0, "tc3.6": 3.6}


TRUTH = {"tc3.0": 3.0, "tc3.6": 3.6}
"""s; the groups' median critical gaps, as the experiment file declares them."""


def test_logistic_regression_recovers_each_groups_critical_gap(recovery: pd.DataFrame) -> None:
    fits = analysis.logistic_critical_gap(recovery).set_index("group")
    assert fits["n_participants"].to_dict() == {"tc3.0": 100, "tc3.6": 100}
    for group, truth in TRUTH.items():
        row = fits.loc[group]
        assert abs(row["t_c"] - truth) <= 0.1, (group, row["t_c"])
        assert row["ci_low"] <= truth <= row["ci_high"], (group, row["ci_low"], row["ci_high"])
    # The gap set spans 1.5 to 6 s.
    gaps = analysis.judgements(recovery)["gap"]
    assert gaps.min() == pytest.approx(1.5, abs=1e-6) and gaps.max() == pytest.approx(6.0, abs=1e-6)


def test_raff_and_maximum_likelihood_recover_each_groups_critical_gap(recovery: pd.DataFrame) -> None:
    raff = analysis.raff_critical_gap(recovery).set_index("group")["t_c"]
    troutbeck = analysis.troutbeck_critical_gap(recovery).set_index("group")["median"]
    for group, truth in TRUTH.items():
        assert abs(raff[group] - truth) <= 0.15, (group, raff[group])
        assert abs(troutbeck[group] - truth) <= 0.15, (group, troutbeck[group])


def test_the_plumert_pattern_of_time_to_spare(tmp_path_factory: pytest.TempPathFactory) -> None:
    """Adults above 12-year-olds above 10-year-olds in mean time to spare, though every
    group chooses the same gaps (the same critical gap distribution), because the children
    start later (Plumert et al. 2004, as reported by Powell, Stroh & Thomas)."""
    frame = batch(tmp_path_factory, "plumert-pattern", 60)
    test = frame[frame["block_kind"] == "test"]
    measures = analysis.by_group_measures(test).set_index("group")
    spare = measures["time_to_spare_mean"]
    assert spare["adult"] > spare["age12"] > spare["age10"], spare.to_dict()
    delay = measures["start_delay_mean"]
    assert delay["adult"] < delay["age12"] < delay["age10"], delay.to_dict()
    # Same gaps chosen: the groups' critical gaps agree within their intervals.
    fits = analysis.logistic_critical_gap(test).set_index("group")
    assert fits["ci_low"].max() < fits["ci_high"].min(), fits[["t_c", "ci_low", "ci_high"]]
