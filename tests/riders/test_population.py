"""Synthetic populations: groups by index, draws by inverse transform, the same person anywhere."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydantic import ValidationError
from scipy import stats

from bikesim.riders.population import (
    LogNormal,
    Normal,
    PopulationSettings,
    Uniform,
    assign_groups,
    participant_ids,
    sample_population,
)


def population(**groups: dict[str, object]) -> PopulationSettings:
    return PopulationSettings.model_validate(
        {"groups": [{"name": name, **fields} for name, fields in groups.items()]})


def test_counts_give_each_group_exactly_its_count_per_cycle() -> None:
    pop = population(a={"count": 3}, b={"count": 1}, c={"count": 2})
    for cycles in (1, 4):
        names = [g.name for g in assign_groups(pop, 6 * cycles)]
        assert (names.count("a"), names.count("b"), names.count("c")) == (3 * cycles, cycles, 2 * cycles)
    # Interleaved, not in blocks: the first participants already mix the groups.
    assert [g.name for g in assign_groups(pop, 6)] == ["a", "c", "a", "b", "c", "a"]
    assert [g.name for g in assign_groups(population(x={"count": 2}, y={"count": 2}), 4)] == [
        "x", "y", "x", "y"]


@pytest.mark.parametrize("shares", [(0.5, 0.5), (0.2, 0.3, 0.5), (0.1, 0.9)])
def test_shares_are_kept_within_one_participant_at_every_size(shares: tuple[float, ...]) -> None:
    pop = population(**{f"g{i}": {"share": s} for i, s in enumerate(shares)})
    groups = [g.name for g in assign_groups(pop, 500)]
    for n in range(1, 501):
        for i, share in enumerate(shares):
            assert abs(groups[:n].count(f"g{i}") - share * n) < 1.0 + 1e-9


def test_a_participant_is_the_same_person_in_a_batch_of_any_size() -> None:
    pop = population(kids={"share": 0.5, "critical_gap": {"distribution": "lognormal", "median": 3.0,
                                                           "sigma": 0.1},
                           "mass": {"distribution": "normal", "mean": 35, "sd": 5}},
                     adults={"share": 0.5, "critical_gap": 3.5})
    small = sample_population(pop, 7, 10)
    large = sample_population(pop, 7, 300)
    assert small == large[:10]
    assert sample_population(pop, 8, 10) != small  # another seed, other people
    assert {p.group for p in small} == {"kids", "adults"}
    assert all(p.rider == {"critical_gap": 3.5} for p in small if p.group == "adults")


def test_draws_follow_the_declared_distributions() -> None:
    """Each value is the distribution's quantile of one uniform draw: compare with scipy's."""
    lognormal = LogNormal(distribution="lognormal", median=3.0, sigma=0.1)
    normal = Normal(distribution="normal", mean=35.0, sd=5.0, low=25.0, high=60.0)
    uniform = Uniform(distribution="uniform", low=1.0, high=2.0)
    for u in np.linspace(0.01, 0.99, 25):
        assert lognormal.quantile(u) == pytest.approx(stats.lognorm.ppf(u, 0.1, scale=3.0), rel=1e-12)
        truncated = stats.truncnorm((25 - 35) / 5, (60 - 35) / 5, loc=35, scale=5)
        assert normal.quantile(u) == pytest.approx(truncated.ppf(u), rel=1e-9)
        assert uniform.quantile(u) == pytest.approx(1.0 + u)
    pop = population(g={"count": 2000, "critical_gap": {"distribution": "lognormal", "median": 3.0,
                                                         "sigma": 0.1}})
    gaps = np.array([p.rider["critical_gap"] for p in sample_population(pop, 1, 2000)])
    assert np.median(gaps) == pytest.approx(3.0, abs=0.03)
    assert np.std(np.log(gaps)) == pytest.approx(0.1, abs=0.01)


@pytest.mark.parametrize(("groups", "message"), [
    ({"a": {"share": 0.5}, "b": {"share": 0.4}}, "shares sum to 0.9"),
    ({"a": {"share": 0.5}, "b": {"count": 4}}, "not a mix"),
    ({"a": {"share": 0.5, "count": 3}}, "exactly one of share and count"),
    ({"a": {"count": 1, "mass": {"distribution": "normal", "mean": 1, "sd": 1, "low": 2,
                                 "high": 1}}}, "must be below high"),
])
def test_bad_populations_are_refused(groups: dict[str, dict[str, object]], message: str) -> None:
    with pytest.raises(ValidationError, match=message):
        population(**groups)


def test_ids_do_not_depend_on_the_batch_size() -> None:
    assert participant_ids(3) == ["S00001", "S00002", "S00003"]
    assert participant_ids(20000)[:3] == participant_ids(3)
    assert math.isfinite(Normal(distribution="normal", mean=0, sd=1).quantile(0.0))
