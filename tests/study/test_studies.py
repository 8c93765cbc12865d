"""Whole synthetic studies through the full lockstep simulation, analysed as a study would be.

Known truths go in (the populations of the experiment files), the analysis must get
them back: a critical gap per group, and the ordering of time to spare that Plumert,
Kearney & Cremer (2004) report. Each study is a real batch on two worker processes.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from bikesim.protocol.load import load_experiment
from bikesim.study import analysis
from bikesim.study.batch import run_batch
from bikesim.study.participant import BatchSpec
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


SIGMA = 0.1  # of ln(critical gap) in both groups, as the experiment file declares it
START_DELAY = {"tc3.0": 0.8, "tc3.6": 1.2}
"""s; each group's mean start delay, as the experiment file declares it."""


def test_the_recovery_population_is_the_one_the_truths_below_describe() -> None:
    loaded = load_experiment(ROOT / "experiments" / "critical-gap-recovery.yaml", population_size=2)
    population = loaded.experiment.population
    assert population is not None
    for group in population.groups:
        assert group.critical_gap.sigma == SIGMA  # type: ignore[union-attr]
        assert group.decision_noise == DECISION_NOISE
        assert group.start_delay == START_DELAY[group.name]
    assert loaded.experiment.rider.reaction_time == REACTION_TIME  # type: ignore[union-attr]


def drawn_spread(frame: pd.DataFrame) -> dict[str, float]:
    """s; the SD of the critical gaps the batch drew for each group's participants."""
    per_participant = frame.groupby("participant").first()
    return {str(group): float(part["param.critical_gap"].std(ddof=1))
            for group, part in per_participant.groupby("group")}


def test_the_mixed_model_recovers_each_groups_median_and_spread(recovery: pd.DataFrame) -> None:
    """The GLMM's median critical gaps lie within 0.1 s of the declared medians and its
    between-participant SD within 30 % of the SD of the critical gaps drawn; every
    credible interval covers its truth. The recovery table of every method is printed."""
    mixed = analysis.mixed_critical_gap(recovery).set_index("group")
    spread = drawn_spread(recovery)
    gee = analysis.logistic_critical_gap(recovery).set_index("group")
    raff = analysis.raff_critical_gap(recovery).set_index("group")
    troutbeck = analysis.troutbeck_critical_gap(recovery).set_index("group")
    print("\ngroup  truth  glmm [95 % CrI]        gee [95 % CI]         raff   troutbeck [95 % CI]"
          "     SD drawn  GLMM SD [95 % CrI]     noise (truth 0.2)")
    for group, truth in TRUTH.items():
        row = mixed.loc[group]
        print(f"{group}  {truth:.2f}   {row['median']:.3f} [{row['ci_low']:.3f}, {row['ci_high']:.3f}]"
              f"   {gee.loc[group, 't_c']:.3f} [{gee.loc[group, 'ci_low']:.3f}, "
              f"{gee.loc[group, 'ci_high']:.3f}]   {raff.loc[group, 't_c']:.3f}  "
              f"{troutbeck.loc[group, 'median']:.3f} [{troutbeck.loc[group, 'ci_low']:.3f}, "
              f"{troutbeck.loc[group, 'ci_high']:.3f}]   {spread[group]:.3f}     "
              f"{row['between_sd']:.3f} [{row['sd_low']:.3f}, {row['sd_high']:.3f}]   "
              f"{row['decision_noise']:.3f}")
    for group, truth in TRUTH.items():
        row = mixed.loc[group]
        assert row["note"] == "", row["note"]
        assert abs(row["median"] - truth) <= 0.1, (group, row["median"])
        assert row["ci_low"] <= truth <= row["ci_high"], (group, row["ci_low"], row["ci_high"])
        assert abs(row["between_sd"] / spread[group] - 1.0) <= 0.3, (group, row["between_sd"],
                                                                      spread[group])
        assert row["sd_low"] <= spread[group] <= row["sd_high"], (group, row["sd_low"],
                                                                  row["sd_high"], spread[group])


REACTION_TIME = 0.5  # s, the rider section's
DECISION_NOISE = 0.2  # s, both groups'
LAG = 1.5  # s, the lane's lag
GAP_SET = (1.5, 2.0, 2.5, 3.0, 3.5, 4.0, 4.5, 5.0, 5.5, 6.0)  # s: the factor's levels and the
BACKGROUND_GAPS = 4  # background's choice, of which each trial draws this many after its gap
CAR_OCCUPIES = 5.0 / 8.0
"""s a car takes to pass a conflict point: SUMO's default car, 5 m long, at the lane's 8 m/s."""


def monte_carlo_waits(median: float, start_delay: float, participants: int, seed: int
                      ) -> np.ndarray:
    """s; the waits at the kerb of the rider model as DESIGN.md and the rider's docstring
    define it, simulated here from those definitions alone.

    A participant's critical gap is log-normal (``median``, σ = :data:`SIGMA`); each of
    their ten trials presents the lag at 0, then gaps opening as each car leaves the
    conflict point (the trial's own gap from the gap set, then four drawn from it), then an
    open road; the rider takes a gap g with probability ``1/(1 + exp(−(g − t_c)/s))`` and
    starts the reaction time plus an exponential wait of mean ``start_delay −
    reaction_time`` after the gap opened. The wait ends when the bicycle passes 0.1 m/s
    (DESIGN.md, start delay), a few hundredths of a second after the push, which this
    leaves out: the simulated median is that much below the batch's.
    """
    rng = np.random.default_rng(seed)
    waits = []
    for _ in range(participants):
        critical = median * math.exp(SIGMA * rng.standard_normal())
        for first in rng.permutation(GAP_SET):
            gaps = [LAG, float(first), *rng.choice(GAP_SET, size=BACKGROUND_GAPS)]
            opened = 0.0  # s; the open road after the last car is always taken
            for gap in gaps:
                if rng.random() < 1.0 / (1.0 + math.exp(-(gap - critical) / DECISION_NOISE)):
                    break
                opened += gap + CAR_OCCUPIES  # the next gap opens as this car leaves
            waits.append(opened + REACTION_TIME
                         + rng.exponential(start_delay - REACTION_TIME))
    return np.asarray(waits)


def test_the_kaplan_meier_median_wait_agrees_with_a_monte_carlo_of_the_rider(
        recovery: pd.DataFrame) -> None:
    """Each group's Kaplan–Meier 95 % interval of the median wait covers the median of
    20 000 simulated waits; the group that starts later and waits for
    longer gaps has a hazard ratio of starting below 1, its whole interval too."""
    km = analysis.kaplan_meier_waiting(recovery).set_index("group")
    for seed, (group, truth) in enumerate(TRUTH.items()):
        simulated = float(np.median(monte_carlo_waits(truth, START_DELAY[group], 2000, seed)))
        row = km.loc[group]
        print(f"\n{group}: KM median wait {row['median']:.3f} s [{row['ci_low']:.3f}, "
              f"{row['ci_high']:.3f}], Monte Carlo {simulated:.3f} s")
        assert row["ci_low"] <= simulated <= row["ci_high"], (group, simulated, row.to_dict())
    cox = analysis.cox_waiting(recovery).set_index("covariate")
    later = cox.loc["group[tc3.6]"]
    print(f"hazard ratio of starting, tc3.6 against tc3.0: {later['hazard_ratio']:.3f} "
          f"[{later['ci_low']:.3f}, {later['ci_high']:.3f}], PH check p {later['ph_p']:.2g}")
    assert later["ci_high"] < 1.0, later.to_dict()
    assert analysis.logrank_waiting(recovery)["p"] < 0.05
