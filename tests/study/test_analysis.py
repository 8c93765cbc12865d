"""Gap-acceptance analysis: each critical-gap estimate recovers the critical gaps of a
synthetic population it did not see, and bad input is refused in one line.

The population: two groups of 100 riders whose critical gaps are log-normal (medians
3.0 s and 3.6 s, σ of ln 0.1). In each of 12 trials a rider is shown the gaps
1.5, 1.75, …, 6.0 s in a random order, takes gap g with probability
1/(1 + exp(−(g − T)/0.15)) for their own critical gap T, and stops at the first one taken;
one trial in ten times out after three gaps.
"""

from __future__ import annotations

import math
import os
import re
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import stats

from bikesim.errors import InputError
from bikesim.study import analysis
from bikesim.study.analysis import (
    RESULT_COLUMNS,
    acceptance_curve,
    analysis_report,
    by_group_measures,
    check_results,
    judgements,
    logistic_critical_gap,
    plot_acceptance,
    power_by_resampling,
    raff_critical_gap,
    read_results,
    troutbeck_critical_gap,
)

GAPS = np.round(np.arange(1.5, 6.0 + 1e-9, 0.25), 2)  # s
TRUTH = {"A": 3.0, "B": 3.6}  # median critical gap per group [s]
SIGMA = 0.1  # of ln(critical gap)
SCALE = 0.15  # s, spread of one rider's decisions around their critical gap


def simulate(medians: dict[str, float], *, participants: int = 100, trials: int = 12,
             seed: int = 1) -> pd.DataFrame:
    """One row per trial of the synthetic population described in the module docstring."""
    rng = np.random.default_rng(seed)
    rows: list[dict[str, Any]] = []
    for group, median in medians.items():
        for i in range(participants):
            critical = median * math.exp(SIGMA * rng.standard_normal())
            for trial in range(trials):
                order = rng.permutation(GAPS)
                limit = 3 if rng.random() < 0.1 else len(order)
                judged: list[float] = []
                taken: list[bool] = []
                for gap in order[:limit]:
                    take = bool(rng.random() < 1.0 / (1.0 + math.exp(-(gap - critical) / SCALE)))
                    judged.append(float(gap))
                    taken.append(take)
                    if take:
                        break
                went = taken[-1]
                collisions = int(went and rng.random() < 0.05)
                rows.append({
                    "participant": f"{group}{i:03d}", "group": group, "trial": trial,
                    "outcome": ("collision" if collisions else "cleared") if went else "timeout",
                    "gaps_judged": judged, "gaps_accepted": taken,
                    "time_to_spare": judged[-1] - 2.0 + 0.3 * rng.standard_normal() if went
                    else math.nan,
                    "start_delay": 0.6 + 0.2 * rng.standard_normal() if went else math.nan,
                    "collisions": collisions,
                })
    return pd.DataFrame(rows)


@pytest.fixture(scope="module")
def pilot() -> pd.DataFrame:
    return simulate(TRUTH)


def by_group(table: pd.DataFrame) -> dict[str, pd.Series[Any]]:
    return {str(row["group"]): row for _, row in table.iterrows()}


def trial_frame(trials: list[tuple[list[float], list[bool]]], group: Any = "g") -> pd.DataFrame:
    """A small results frame: one participant per trial."""
    return pd.DataFrame([{"participant": f"p{i}", "group": group, "trial": 0, "outcome": "cleared",
                          "gaps_judged": gaps, "gaps_accepted": taken, "time_to_spare": 1.0,
                          "start_delay": 0.5, "collisions": 0}
                         for i, (gaps, taken) in enumerate(trials)])


# --- the judgements and the acceptance curve ---------------------------------------------

def test_judgements_are_one_row_per_gap_judged(pilot: pd.DataFrame) -> None:
    table = judgements(pilot)
    assert list(table.columns) == ["participant", "group", "trial", "gap", "accepted"]
    assert len(table) == sum(len(gaps) for gaps in pilot["gaps_judged"])
    assert table["accepted"].sum() == sum(any(taken) for taken in pilot["gaps_accepted"])
    first = pilot.iloc[0]
    rows = table[(table["participant"] == first["participant"]) & (table["trial"] == first["trial"])]
    assert rows["gap"].tolist() == first["gaps_judged"]
    assert rows["accepted"].tolist() == [int(taken) for taken in first["gaps_accepted"]]


def test_the_acceptance_curve_rises_with_the_gap(pilot: pd.DataFrame) -> None:
    curve = acceptance_curve(pilot)
    table = judgements(pilot)
    for group in TRUTH:
        rows = curve[curve["group"] == group]
        assert rows["n"].sum() == (table["group"] == group).sum()
        assert np.allclose(rows["gap_high"] - rows["gap_low"], 0.5)
        share = rows["share"].to_numpy()
        assert share[0] < 0.05 and share[-1] > 0.95
        assert np.all(np.diff(share) > -0.03), share
        assert np.all((rows["ci_low"] <= share) & (share <= rows["ci_high"]))
        # The 95 % Wilson score interval, written out.
        n, p = rows["n"].to_numpy(), share
        centre = (p + 1.96**2 / (2 * n)) / (1 + 1.96**2 / n)
        half = 1.96 / (1 + 1.96**2 / n) * np.sqrt(p * (1 - p) / n + 1.96**2 / (4 * n**2))
        assert np.allclose(rows["ci_low"], centre - half, atol=1e-4)
        assert np.allclose(rows["ci_high"], centre + half, atol=1e-4)
    # Between the two medians the group with the shorter critical gaps accepts more.
    middle = curve[curve["gap_low"] == 3.0].set_index("group")["share"]
    assert middle["A"] > middle["B"] + 0.3


# --- critical gaps -----------------------------------------------------------------------

def test_the_logistic_critical_gap_is_the_median_participants(pilot: pd.DataFrame) -> None:
    table = logistic_critical_gap(pilot)
    for group, row in by_group(table).items():
        assert row["note"] == ""
        assert row["n_participants"] == 100
        assert abs(row["t_c"] - TRUTH[group]) <= 0.1, row
        assert row["ci_low"] <= TRUTH[group] <= row["ci_high"], row
        assert row["t_c"] == pytest.approx(-row["beta0"] / row["beta1"])
        assert row["ci_high"] - row["ci_low"] < 0.4


def test_unweighted_judgements_over_represent_hesitant_riders(pilot: pd.DataFrame) -> None:
    """Riders with long critical gaps judge more gaps per trial, so without equal
    participant weights the 50 % point moves up."""
    weighted = by_group(logistic_critical_gap(pilot))
    pooled = by_group(logistic_critical_gap(pilot, equal_weights=False))
    for group in TRUTH:
        assert pooled[group]["t_c"] > weighted[group]["t_c"] + 0.02


def test_a_group_without_variation_gets_a_note_not_a_crash() -> None:
    never = trial_frame([([2.0, 3.0], [False, False]), ([4.0], [False])], group="never")
    separated = trial_frame([([2.0, 4.0], [False, True]), ([2.5, 3.5], [False, True])],
                            group=None)
    table = logistic_critical_gap(pd.concat([never, separated], ignore_index=True))
    rows = by_group(table)
    assert set(rows) == {"never", "all"}
    for row in rows.values():
        assert math.isnan(row["t_c"]) and math.isnan(row["ci_low"])
        assert row["note"]
    assert "separation" in rows["all"]["note"]
    assert "accepted" in rows["never"]["note"]


def test_raff_interpolates_between_the_gaps_where_the_counts_cross() -> None:
    """Raff (1950): accepted 3, 4, 5 s and rejected 1, 2, 3.5 s. Accepted shorter than t is
    0 at 3 s and 1 at 3.5 s; rejected longer than t is 1 at 3 s and 0 at 3.5 s: they cross
    halfway, at 3.25 s."""
    frame = trial_frame([([1.0, 3.0], [False, True]), ([2.0, 4.0], [False, True]),
                         ([3.5, 5.0], [False, True])])
    row = by_group(raff_critical_gap(frame))["g"]
    assert row["t_c"] == pytest.approx(3.25)
    assert (row["n_accepted"], row["n_rejected"]) == (3, 3)


def test_raff_recovers_the_median(pilot: pd.DataFrame) -> None:
    """Raff (1950) on the synthetic population, to within 0.15 s."""
    for group, row in by_group(raff_critical_gap(pilot)).items():
        assert row["note"] == ""
        assert abs(row["t_c"] - TRUTH[group]) <= 0.15, row


def test_troutbeck_recovers_the_median(pilot: pd.DataFrame) -> None:
    """Troutbeck (1992) maximum likelihood: the median within 0.15 s, the fit at the maximum
    of the log-likelihood written out here with scipy's log-normal, and the trials it used
    and dropped counted as the frame holds them."""
    table = troutbeck_critical_gap(pilot)
    for group, row in by_group(table).items():
        assert row["note"] == ""
        assert abs(row["median"] - TRUTH[group]) <= 0.15, row
        assert row["ci_low"] < row["median"] < row["ci_high"]
        assert row["ci_high"] - row["ci_low"] < 0.3
        assert row["mean"] == pytest.approx(math.exp(row["mu"] + row["sigma"] ** 2 / 2))
        assert 0.05 < row["sigma"] < 0.25
        trials = pilot[pilot["group"] == group]
        accepted: list[float] = []
        rejected: list[float] = []
        inconsistent = 0
        for gaps, taken in zip(trials["gaps_judged"], trials["gaps_accepted"], strict=True):
            if not taken[-1]:
                continue
            a, r = gaps[-1], max(gaps[:-1], default=0.0)
            if a <= r:
                inconsistent += 1
            else:
                accepted.append(a)
                rejected.append(r)
        assert row["n_trials"] == len(accepted)
        assert row["n_dropped_inconsistent"] == inconsistent
        assert row["n_dropped_not_accepted"] == sum(not t[-1] for t in trials["gaps_accepted"])

        best = log_likelihood(row["mu"], row["sigma"], accepted, rejected)
        for d_mu, factor in ((0.01, 1.0), (-0.01, 1.0), (0.0, 1.05), (0.0, 0.95)):
            assert log_likelihood(row["mu"] + d_mu, row["sigma"] * factor, accepted, rejected) < best


def log_likelihood(mu: float, sigma: float, accepted: list[float], rejected: list[float]) -> float:
    """Σ ln(F(a) − F(r)) for log-normal critical gaps (Troutbeck 1992), by scipy."""
    law = stats.lognorm(s=sigma, scale=math.exp(mu))
    return float(np.sum(np.log(law.cdf(accepted) - law.cdf(rejected))))


def test_troutbeck_drops_trials_with_a_longer_gap_rejected() -> None:
    """Troutbeck (1992): a trial whose accepted gap is no longer than a gap it rejected
    bounds no critical gap; it is dropped and counted, as is a trial without acceptance.
    (The kept trials' intervals (2, 3], (2.5, 4], (3.2, 3.4] and (0, 3.5] overlap without a
    common stretch, so their likelihood has a maximum.)"""
    frame = trial_frame([([4.0, 3.0], [False, True]), ([2.0, 3.0], [False, True]),
                         ([2.5, 4.0], [False, True]), ([3.2, 3.4], [False, True]),
                         ([3.5], [True]), ([2.0], [False])])
    row = by_group(troutbeck_critical_gap(frame))["g"]
    assert (row["n_trials"], row["n_dropped_inconsistent"], row["n_dropped_not_accepted"]) == (4, 1, 1)
    assert row["note"] == "" and 2.5 < row["median"] < 3.5


SEPARATED = [([1.5, 2.5], [False, True]), ([2.0, 4.0], [False, True]), ([1.0, 2.0, 5.0],
             [False, False, True])]
"""Every rejected gap (at most 2.0 s) shorter than every accepted one (at least 2.5 s)."""


def test_separated_judgements_are_not_estimable_and_say_why() -> None:
    """With every rejected gap shorter than every accepted one, the logistic likelihood
    grows without bound with the slope, and Troutbeck's is 1 for any median between the
    two with σ → 0: neither has an estimate, and each note says so with the two bounds.
    Raff's counts are equal over that whole stretch; its t_c is the middle, and says so."""
    frame = trial_frame(SEPARATED)
    rejected = max(max(gaps[:-1]) for gaps, _ in SEPARATED)
    accepted = min(gaps[-1] for gaps, _ in SEPARATED)
    bounds = (analysis.significant(rejected), analysis.significant(accepted))
    logistic = by_group(logistic_critical_gap(frame))["g"]
    assert math.isnan(logistic["t_c"]) and math.isnan(logistic["ci_high"])
    assert logistic["note"].startswith("not estimable: separation")
    troutbeck = by_group(troutbeck_critical_gap(frame))["g"]
    assert math.isnan(troutbeck["median"]) and math.isnan(troutbeck["ci_high"])
    assert troutbeck["note"].startswith("not estimable: flat likelihood")
    raff = by_group(raff_critical_gap(frame))["g"]
    assert raff["t_c"] == pytest.approx((rejected + accepted) / 2)
    for note in (logistic["note"], troutbeck["note"], raff["note"]):
        assert all(f"{bound} s" in note for bound in bounds), note


def test_a_singular_or_indefinite_matrix_is_not_positive_definite() -> None:
    """The test behind "singular Hessian" (Troutbeck) and a singular covariance (logistic):
    a matrix with a direction of (numerically) zero curvature does not pass."""
    assert analysis._positive_definite(np.array([[2.0, 0.3], [0.3, 1.0]]))
    assert not analysis._positive_definite(np.array([[1.0, 1.0], [1.0, 1.0]]))  # rank 1
    assert not analysis._positive_definite(np.array([[1.0, 0.0], [0.0, 1e-13]]))
    assert not analysis._positive_definite(np.array([[1.0, 0.0], [0.0, -1.0]]))
    assert not analysis._positive_definite(np.array([[np.nan, 0.0], [0.0, 1.0]]))


def test_analyze_prints_significant_digits_and_not_estimable(tmp_path: Path) -> None:
    """What ``bikesim analyze`` prints for the separated trials and the pilot: every number
    to three significant digits (at most 7 digits in a row), "not estimable" where the
    tables have no estimate."""
    from rich.console import Console

    from bikesim.study.report import analysis_tables

    for name, frame in (("separated", trial_frame(SEPARATED)), ("pilot", simulate(TRUTH, participants=10))):
        path = tmp_path / f"{name}.parquet"
        frame.to_parquet(path)
        console = Console(width=400, record=True, file=open(os.devnull, "w"))  # noqa: SIM115
        for item in analysis_tables(path):
            console.print(item)
        text = console.export_text()
        assert max(len(run) for run in re.findall(r"\d+", text)) <= 7, name
        assert ("not estimable" in text) == (name == "separated"), name


@pytest.mark.parametrize("seed", range(5))
def test_significant_keeps_three_digits_at_any_magnitude(seed: int) -> None:
    """``significant``: within half a unit of the third digit of the value, and no longer than
    its sign, 7 digits and a point (positional) or a mantissa and an exponent."""
    rng = np.random.default_rng(seed)
    values = rng.choice([-1.0, 1.0], 400) * 10.0 ** rng.uniform(-300.0, 300.0, 400)
    for value in [*values, 0.0, 9.996, 999.5, 0.0001, 1e6]:
        text = analysis.significant(float(value))
        assert len(text) <= 10, text
        assert float(text) == pytest.approx(value, rel=5e-3, abs=0.0), (value, text)
    assert analysis.significant(math.nan) == "—"


def test_an_open_ended_gap_bounds_the_critical_gap_from_below_only() -> None:
    """A gap no vehicle closed (NaN) has no size: the judgements leave it out, and
    Troutbeck's likelihood takes it as infinitely long, so the trial only says the critical
    gap exceeds the longest gap rejected."""
    closed = [([2.0, 3.0], [False, True]), ([2.5, 3.5], [False, True]), ([3.0, 4.0], [False, True])]
    frame = trial_frame([*closed, ([3.2, math.nan], [False, True])])
    table = judgements(frame)
    assert len(table) == 8 - 1 and not table["gap"].isna().any()
    with_open = by_group(troutbeck_critical_gap(frame))["g"]
    without = by_group(troutbeck_critical_gap(trial_frame(closed)))["g"]
    assert with_open["n_trials"] == 4
    assert with_open["median"] > without["median"]


# --- per-group measures ------------------------------------------------------------------

def test_by_group_measures_are_numpys(pilot: pd.DataFrame) -> None:
    rows = by_group(by_group_measures(pilot))
    for group in TRUTH:
        trials = pilot[pilot["group"] == group]
        row = rows[group]
        for measure in ("time_to_spare", "start_delay"):
            values = trials[measure].to_numpy()
            values = values[~np.isnan(values)]
            n = len(values)
            assert row[f"{measure}_n"] == n < len(trials)
            assert row[f"{measure}_mean"] == pytest.approx(np.mean(values))
            assert row[f"{measure}_sd"] == pytest.approx(np.std(values, ddof=1))
            half = stats.t.ppf(0.975, n - 1) * np.std(values, ddof=1) / math.sqrt(n)
            assert row[f"{measure}_ci_low"] == pytest.approx(np.mean(values) - half)
            assert row[f"{measure}_ci_high"] == pytest.approx(np.mean(values) + half)
        collided = (trials["collisions"] > 0).to_numpy()
        assert row["collision_trials"] == collided.sum() > 0
        assert row["collision_rate"] == pytest.approx(collided.mean())
        assert row["collision_ci_low"] < row["collision_rate"] < row["collision_ci_high"]
        counts = trials["outcome"].value_counts()
        for outcome in ("cleared", "collision", "timeout", "aborted", "error"):
            assert row[f"outcome_{outcome}"] == counts.get(outcome, 0)
        assert row["n_trials"] == len(trials) and row["n_participants"] == 100


# --- design power ------------------------------------------------------------------------

def test_power_is_high_for_a_big_difference(pilot: pd.DataFrame) -> None:
    table = power_by_resampling(pilot, [50], replicates=20, seed=3)
    row = table.iloc[0]
    assert (row["n_participants"], row["replicates"], row["n_failed"]) == (50, 20, 0)
    assert row["detected_share"] >= 0.9
    assert row["ci_low"] <= row["detected_share"] <= row["ci_high"]


def test_power_is_near_alpha_without_a_difference(pilot: pd.DataFrame) -> None:
    """Both groups are the same riders (group A's trials, relabelled): the resampled
    populations have equal critical gaps, so detection should be about alpha."""
    first = pilot[pilot["group"] == "A"]
    copy = first.assign(group="B", participant="copy-" + first["participant"])
    table = power_by_resampling(pd.concat([first, copy], ignore_index=True), [10, 50],
                                replicates=20, seed=4)
    assert list(table["n_participants"]) == [10, 50]
    assert (table["n_failed"] == 0).all()
    assert (table["detected_share"] < 0.2).all(), table


# --- the plot and the report -------------------------------------------------------------

def test_the_acceptance_plot_is_written(pilot: pd.DataFrame, tmp_path: Path) -> None:
    path = tmp_path / "acceptance.png"
    plot_acceptance(pilot, path)
    assert path.stat().st_size > 1000
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_the_report_holds_every_table(pilot: pd.DataFrame) -> None:
    report = analysis_report(pilot)
    assert set(report) == {"acceptance_curve", "logistic_critical_gap", "raff_critical_gap",
                           "troutbeck_critical_gap", "by_group_measures"}
    for name, table in report.items():
        assert set(TRUTH) <= set(table["group"]), name


def test_results_read_back_from_parquet(pilot: pd.DataFrame, tmp_path: Path) -> None:
    path = tmp_path / "results.parquet"
    pilot.to_parquet(path)
    frame = read_results(path)
    assert isinstance(frame["gaps_judged"].iloc[0], np.ndarray)
    pd.testing.assert_frame_equal(judgements(frame), judgements(pilot))
    assert logistic_critical_gap(frame)["t_c"].tolist() == pytest.approx(
        logistic_critical_gap(pilot)["t_c"].tolist())


# --- bad input ---------------------------------------------------------------------------

def bad_frames() -> list[tuple[str, pd.DataFrame, str]]:
    good = trial_frame([([2.0, 4.0], [False, True])])
    return [
        ("empty", pd.DataFrame(columns=list(RESULT_COLUMNS)), "no trials"),
        ("missing columns", good.drop(columns=["gaps_accepted", "outcome"]),
         "outcome, gaps_accepted"),
        ("lengths differ", trial_frame([([2.0, 4.0], [True])]), "1 accepted flags"),
        ("accepted not last", trial_frame([([2.0, 4.0], [True, False])]), "only the last"),
        ("negative gap", trial_frame([([-1.0, 4.0], [False, True])]), "positive"),
        ("not a list", good.assign(gaps_judged="2.0 4.0"), "must be a list"),
        ("not numbers", good.assign(start_delay="soon"), "must be numbers"),
    ]


@pytest.mark.parametrize(("frame", "expected"), [(frame, expected) for _, frame, expected in bad_frames()],
                         ids=[name for name, _, _ in bad_frames()])
def test_a_bad_results_frame_is_refused_in_one_line(frame: pd.DataFrame, expected: str) -> None:
    with pytest.raises(InputError) as caught:
        check_results(frame, "batch.parquet")
    message = str(caught.value)
    assert message.startswith("batch.parquet: ") and expected in message and "\n" not in message


def test_a_file_that_is_not_parquet_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "results.parquet"
    path.write_text("participant,group\np1,A\n")
    with pytest.raises(InputError) as caught:
        read_results(path)
    message = str(caught.value)
    assert message.startswith(f"{path}: ") and "parquet" in message and "\n" not in message
    with pytest.raises(InputError, match="cannot be read"):
        read_results(tmp_path / "missing.parquet")


def test_a_parquet_file_without_the_columns_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "other.parquet"
    pd.DataFrame({"participant": ["p1"], "trial": [0]}).to_parquet(path)
    with pytest.raises(InputError, match="lacks the column"):
        read_results(path)


def test_power_needs_exactly_two_groups(pilot: pd.DataFrame) -> None:
    third = pilot[pilot["group"] == "A"].assign(group="C")
    with pytest.raises(InputError) as caught:
        power_by_resampling(pd.concat([pilot, third]), [10], replicates=2, seed=0)
    assert "exactly two groups, not 3" in str(caught.value)
    assert "\n" not in str(caught.value)


# --- the mixed model, the waits and --json -----------------------------------------------

def with_waits(frame: pd.DataFrame, seed: int = 2) -> pd.DataFrame:
    """``frame`` with a wait at the kerb per trial: group B waits twice as long on average
    (exponential waits of mean 4 s and 8 s); a trial that took no gap timed out at 30 s."""
    rng = np.random.default_rng(seed)
    went = frame["gaps_accepted"].map(lambda flags: bool(flags[-1]))
    mean = np.where(frame["group"] == "B", 8.0, 4.0)
    return frame.assign(start_moving=np.where(went, rng.exponential(mean), math.nan),
                        duration=np.where(went, 40.0, 30.0))


def product_limit_median(waiting: np.ndarray, crossed: np.ndarray) -> float:
    """s; the Kaplan–Meier median from its definition: the first event time t at which
    S(t) = Π (1 − d_j/n_j) falls to 0.5 or below (n_j at risk, d_j starting at t_j)."""
    survival = 1.0
    for t in np.unique(waiting[crossed == 1]):
        survival *= 1.0 - np.sum((waiting == t) & (crossed == 1)) / np.sum(waiting >= t)
        if survival <= 0.5:
            return float(t)
    return math.inf


def test_timeouts_enter_the_waiting_models_censored_not_dropped(pilot: pd.DataFrame) -> None:
    """Turning every third crossing of group A into a timeout at 12 s keeps every trial,
    counts exactly those (and the pilot's own timeouts) as censored, and gives the
    product-limit median of the censored data, which is not the median with them dropped."""
    frame = with_waits(pilot)
    crossings = frame.index[(frame["group"] == "A") & frame["start_moving"].notna()]
    turned = crossings[::3]
    censored = frame.copy()
    censored.loc[turned, "start_moving"] = math.nan
    censored.loc[turned, "outcome"] = "timeout"
    censored.loc[turned, "duration"] = 12.0
    waits = analysis.waiting_times(censored)
    assert len(waits) == len(frame)
    a = waits[waits["group"] == "A"]
    assert int((a["crossed"] == 0).sum()) == len(turned) + int(
        frame.loc[frame["group"] == "A", "start_moving"].isna().sum())
    assert np.all(a.loc[a["outcome"] == "timeout", "crossed"] == 0)
    km = by_group(analysis.kaplan_meier_waiting(censored))["A"]
    assert km["n_trials"] == int((frame["group"] == "A").sum())
    assert km["n_censored"] == int((a["crossed"] == 0).sum())
    expected = product_limit_median(a["waiting"].to_numpy(), a["crossed"].to_numpy())
    assert km["median"] == pytest.approx(expected, abs=1e-12)
    kept = a[a["crossed"] == 1]
    dropped = product_limit_median(kept["waiting"].to_numpy(), kept["crossed"].to_numpy())
    assert dropped != expected
    assert km["ci_low"] <= km["median"] <= km["ci_high"]


def test_the_cox_model_sees_the_slower_group(pilot: pd.DataFrame) -> None:
    """Group B's waits are exponential with half the rate of A's: its hazard ratio is
    0.5 within its 95 % interval, and the proportional-hazards check has a p-value."""
    cox = analysis.cox_waiting(with_waits(pilot)).set_index("covariate")
    row = cox.loc["group[B]"]
    assert row["ci_low"] <= 0.5 <= row["ci_high"], row.to_dict()
    assert 0.0 <= row["ph_p"] <= 1.0
    assert analysis.logrank_waiting(with_waits(pilot))["p"] < 0.05


def test_the_mixed_model_recovers_the_pilots_medians(pilot: pd.DataFrame) -> None:
    """The pilot's riders decide with the logistic scale SCALE: the GLMM's medians cover
    TRUTH and its decision noise is SCALE within 20 %."""
    mixed = by_group(analysis.mixed_critical_gap(pilot))
    for group, truth in TRUTH.items():
        assert mixed[group]["ci_low"] <= truth <= mixed[group]["ci_high"], mixed[group].to_dict()
        assert abs(mixed[group]["decision_noise"] / SCALE - 1.0) < 0.2
        assert mixed[group]["sd_low"] < mixed[group]["between_sd"] < mixed[group]["sd_high"]


def test_a_single_participant_has_no_spread_between_participants() -> None:
    frame = simulate({"A": 3.0}, participants=1, trials=40)
    row = by_group(analysis.mixed_critical_gap(frame))["A"]
    assert math.isnan(row["median"]) and row["note"].startswith("not estimable: ")


def test_analyze_writes_every_estimate_under_its_stable_key(tmp_path: Path) -> None:
    """``bikesim analyze --json`` writes each key the docs list, with the numbers the
    analysis functions give."""
    import orjson

    from tests.conftest import run_cli

    frame = with_waits(simulate(TRUTH, participants=30))
    results, out = tmp_path / "results.parquet", tmp_path / "estimates.json"
    frame.to_parquet(results)
    done = run_cli("analyze", results, "--json", out)
    assert done.returncode == 0, done.stderr
    written = orjson.loads(out.read_bytes())
    groups = sorted(TRUTH)
    for method in ("glmm", "gee", "raff", "troutbeck"):
        for group in groups:
            assert set(written["critical_gap"][method][group]) == {"estimate", "low", "high"}
    for group in groups:
        assert set(written["between_participant_sd"][group]) == {"estimate", "low", "high"}
        assert set(written["waiting"]["km_median"][group]) == {"estimate", "low", "high"}
        assert set(written["time_to_spare"][group]) == {"mean", "low", "high"}
    assert set(written["waiting"]["cox"]["group[B]"]) == {"hazard_ratio", "low", "high"}
    assert 0.0 <= written["waiting"]["logrank_p"] < 0.05
    gee = by_group(logistic_critical_gap(frame))
    mixed = by_group(analysis.mixed_critical_gap(frame))
    km = by_group(analysis.kaplan_meier_waiting(frame))
    spare = by_group(by_group_measures(frame))
    for group in groups:
        assert written["critical_gap"]["gee"][group]["estimate"] == gee[group]["t_c"]
        assert written["critical_gap"]["glmm"][group]["low"] == mixed[group]["ci_low"]
        assert written["between_participant_sd"][group]["estimate"] == mixed[group]["between_sd"]
        assert written["waiting"]["km_median"][group]["estimate"] == km[group]["median"]
        assert written["time_to_spare"][group]["mean"] == spare[group]["time_to_spare_mean"]
        assert written["critical_gap"]["raff"][group]["low"] is None
    assert written["not_estimable"] == {}


@pytest.mark.parametrize(("args", "expected"), [
    (["--by", "colour"], "--by: 'colour': is not a column of the results"),
    (["--covariate", "colour"], "--covariate: 'colour': is not a column of the results"),
    (["--covariate", "group"], "--covariate: 'group': is not a numeric column"),
    (["--seed", "-1"], "--seed: -1: must be ≥ 0"),
    (["--power", "4", "--replicates", "0"], "--replicates: 0: must be at least 1"),
])
def test_analyze_refuses_a_bad_option_in_one_line_before_any_output(
        pilot: pd.DataFrame, tmp_path: Path, args: list[str], expected: str) -> None:
    from tests.conftest import run_cli

    results = tmp_path / "results.parquet"
    with_waits(pilot).to_parquet(results)
    done = run_cli("analyze", results, *args, "--json", tmp_path / "out.json")
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"bikesim: error: {expected}"), done.stderr
    assert done.stdout == ""
    assert not (tmp_path / "out.json").exists()


def test_results_without_the_waits_say_so_in_the_json(pilot: pd.DataFrame) -> None:
    written = analysis.estimates(pilot)
    assert written["waiting"] == {"km_median": {}, "logrank_p": None, "cox": {}}
    assert "start_moving" in written["not_estimable"]["waiting"]


def test_time_to_spare_rises_with_the_accepted_gap_and_start_delay_does_not(
        pilot: pd.DataFrame) -> None:
    """The pilot's time to spare is the gap taken − 2 s plus noise, its start delay does
    not depend on the gap: slopes 1 and 0, each inside its 95 % interval."""
    lines = analysis.measures_by_gap(pilot).set_index(["group", "measure"])
    for group in TRUTH:
        spare, delay = lines.loc[(group, "time_to_spare")], lines.loc[(group, "start_delay")]
        assert spare["slope_low"] <= 1.0 <= spare["slope_high"], spare.to_dict()
        assert spare["intercept"] == pytest.approx(-2.0, abs=0.3)
        assert delay["slope_low"] <= 0.0 <= delay["slope_high"], delay.to_dict()


def test_tight_fits_are_a_share_with_its_wilson_interval(pilot: pd.DataFrame) -> None:
    """The share of crossings under 1 s to spare, and the Wilson (1927) interval computed
    here from its formula."""
    table = by_group(analysis.tight_fits(pilot))
    z = stats.norm.ppf(0.975)
    for group in TRUTH:
        spare = pilot.loc[pilot["group"] == group, "time_to_spare"].dropna().to_numpy()
        n, k = len(spare), int((spare < 1.0).sum())
        p = k / n
        middle = (p + z**2 / (2 * n)) / (1 + z**2 / n)
        half = z * math.sqrt(p * (1 - p) / n + z**2 / (4 * n**2)) / (1 + z**2 / n)
        row = table[group]
        assert (row["n_trials"], row["n_tight"]) == (n, k)
        assert row["ci_low"] == pytest.approx(middle - half, abs=1e-12)
        assert row["ci_high"] == pytest.approx(middle + half, abs=1e-12)


@given(st.lists(st.tuples(st.integers(1, 400), st.booleans()), min_size=1, max_size=60))
@settings(max_examples=40, deadline=None)
def test_the_kaplan_meier_median_is_the_product_limit_one(waits: list[tuple[int, bool]]) -> None:
    """For any waits (in 0.1 s steps, ties allowed) and any of them cut off by a timeout,
    every trial is kept, the censored ones are counted, and the median is the product-limit
    median of the definition."""
    frame = pd.DataFrame([{"participant": f"p{i}", "group": "g", "trial": 0,
                           "outcome": "cleared" if crossed else "timeout",
                           "start_moving": tenths / 10.0 if crossed else math.nan,
                           "duration": tenths / 10.0 + (5.0 if crossed else 0.0)}
                          for i, (tenths, crossed) in enumerate(waits)])
    row = by_group(analysis.kaplan_meier_waiting(frame))["g"]
    assert row["n_trials"] == len(waits)
    assert row["n_censored"] == sum(not crossed for _, crossed in waits)
    table = analysis.waiting_times(frame)
    expected = product_limit_median(table["waiting"].to_numpy(), table["crossed"].to_numpy())
    if row["n_crossed"] == 0:
        assert math.isnan(row["median"]) and row["note"].startswith("not estimable")
    else:
        assert row["median"] == expected, (row.to_dict(), expected)


def test_the_mixed_model_takes_a_covariate_out_of_the_spread_between_participants() -> None:
    """Younger riders need longer gaps: each participant's critical gap is
    ``3.0·exp(SIGMA·z) − 0.2·(age − 9)`` [s], ages uniform on 6–12 years. With ``age`` as a
    covariate the median (at the judgements' mean age) covers the drawn participants' median
    there, and the SD between participants covers the spread of what age leaves (the drawn
    ``3.0·exp(SIGMA·z)``); without it, age's spread is counted between participants, and the
    SD is larger."""
    rng = np.random.default_rng(5)
    rows: list[dict[str, Any]] = []
    residual: list[float] = []
    for i in range(150):
        age = float(rng.uniform(6.0, 12.0))
        own = 3.0 * math.exp(SIGMA * rng.standard_normal())
        residual.append(own)
        critical = own - 0.2 * (age - 9.0)
        for trial in range(12):
            judged: list[float] = []
            taken: list[bool] = []
            for gap in rng.permutation(GAPS):
                take = bool(rng.random() < 1.0 / (1.0 + math.exp(-(gap - critical) / SCALE)))
                judged.append(float(gap))
                taken.append(take)
                if take:
                    break
            rows.append({"participant": f"P{i:03d}", "group": "A", "trial": trial, "age": age,
                         "gaps_judged": judged, "gaps_accepted": taken})
    frame = pd.DataFrame(rows)
    with_age = by_group(analysis.mixed_critical_gap(frame, covariates=["age"]))["A"]
    without = by_group(analysis.mixed_critical_gap(frame))["A"]
    # The drawn participants' median, at the mean age over the judgements (the model
    # centres the covariate there: a younger rider lets more gaps go, so judges more).
    judged_age = analysis.judgements(frame, ["age"])["age"].mean()
    truth = float(np.median(residual)) - 0.2 * (judged_age - 9.0)
    assert with_age["ci_low"] <= truth <= with_age["ci_high"], with_age.to_dict()
    drawn_sd = float(np.std(residual, ddof=1))
    assert with_age["sd_low"] <= drawn_sd <= with_age["sd_high"], (drawn_sd, with_age.to_dict())
    assert without["between_sd"] > with_age["sd_high"], (without.to_dict(), with_age.to_dict())


def test_a_covariate_that_is_not_a_column_is_refused_by_the_mixed_model(pilot: pd.DataFrame) -> None:
    with pytest.raises(InputError, match="is not a column of the results"):
        analysis.mixed_critical_gap(pilot, covariates=["age"])
