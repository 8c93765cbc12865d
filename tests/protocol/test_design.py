"""Latin squares (Williams 1949), seeded shuffles and constrained random orders.

The checks here are written from the definitions, not from the code under test: a
Latin square has each condition once in every row and position; Williams' design has
each ordered pair of different conditions adjacent equally often; a constrained
order holds every condition its number of times and never breaks a constraint, and
when none is found an exhaustive search of our own finds none either.
"""

from __future__ import annotations

import itertools
from collections import Counter
from collections.abc import Sequence

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bikesim.protocol.design import (
    Constraint,
    OrderError,
    check_order,
    constrained_order,
    latin_square,
    order_generator,
    shuffled,
)


def adjacent_pairs(rows: Sequence[Sequence[int]]) -> Counter[tuple[int, int]]:
    return Counter((row[i], row[i + 1]) for row in rows for i in range(len(row) - 1))


@pytest.mark.parametrize("n", range(1, 13))
@pytest.mark.parametrize("carryover", [True, False])
def test_every_n_rows_are_a_latin_square(n: int, carryover: bool) -> None:
    rows = latin_square(n, carryover=carryover)
    assert len(rows) == (2 * n if carryover and n % 2 and n > 1 else n)
    for start in range(0, len(rows), n):
        square = rows[start:start + n]
        for row in square:
            assert sorted(row) == list(range(n))
        for position in range(n):
            assert sorted(row[position] for row in square) == list(range(n)), (start, position)


@pytest.mark.parametrize("n", [2, 4, 6, 8, 10, 12, 16])
def test_an_even_williams_square_has_each_ordered_pair_adjacent_exactly_once(n: int) -> None:
    rows = latin_square(n)
    pairs = adjacent_pairs(rows)
    expected = {(a, b): 1 for a in range(n) for b in range(n) if a != b}
    assert dict(pairs) == expected


@pytest.mark.parametrize("n", [3, 5, 7, 9, 11])
def test_an_odd_williams_design_has_each_ordered_pair_adjacent_exactly_twice(n: int) -> None:
    pairs = adjacent_pairs(latin_square(n))
    assert dict(pairs) == {(a, b): 2 for a in range(n) for b in range(n) if a != b}


def test_the_cyclic_square_is_not_carry_over_balanced_but_the_williams_square_is() -> None:
    # The cyclic square of four always puts 1 after 0, never 0 after 1.
    cyclic = adjacent_pairs(latin_square(4, carryover=False))
    assert cyclic[(0, 1)] == 3 and cyclic[(1, 0)] == 0
    assert latin_square(4) == ((0, 1, 3, 2), (1, 2, 0, 3), (2, 3, 1, 0), (3, 0, 2, 1))


def test_a_shuffle_is_fisher_yates_on_the_generators_uniform_doubles() -> None:
    # Written out from the documented algorithm, so a change of it (or of the seeding) shows.
    rng = np.random.default_rng(np.random.SeedSequence([2004, 3], spawn_key=(2, 1)))
    uniforms = rng.random(6)
    expected = list(range(6))
    for i in range(5, 0, -1):
        j = min(int(uniforms[i] * (i + 1)), i)
        expected[i], expected[j] = expected[j], expected[i]
    assert shuffled(range(6), order_generator(2004, 3, 1)) == expected


def test_orders_differ_between_participants_and_blocks_and_repeat_for_the_same_one() -> None:
    items = list(range(10))
    first = shuffled(items, order_generator(5, 0, 0))
    assert shuffled(items, order_generator(5, 0, 0)) == first
    assert shuffled(items, order_generator(5, 1, 0)) != first
    assert shuffled(items, order_generator(5, 0, 1)) != first
    assert shuffled(items, order_generator(5, 0)) != first  # the block order's own generator


def test_an_unconstrained_order_is_uniform_over_the_orders_of_the_trials() -> None:
    # Two conditions, A twice and B once: the three orders AAB, ABA, BAA each a third.
    rng = np.random.default_rng(1)
    counts = Counter(tuple(constrained_order([2, 1], [], rng)) for _ in range(6000))
    assert set(counts) == {(0, 0, 1), (0, 1, 0), (1, 0, 0)}
    for count in counts.values():
        assert abs(count / 6000 - 1 / 3) < 0.03


def test_check_order_finds_runs_and_close_repeats() -> None:
    levels = Constraint((0, 1, 2))
    assert check_order([0, 0, 1], [Constraint(levels.levels, max_run=1)]) is not None
    assert check_order([0, 1, 0], [Constraint(levels.levels, max_run=1)]) is None
    assert check_order([0, 1, 0], [Constraint(levels.levels, min_distance=3)]) is not None
    assert check_order([0, 1, 2, 0], [Constraint(levels.levels, min_distance=3)]) is None


def satisfies(sequence: Sequence[int], constraints: Sequence[Constraint]) -> bool:
    """The constraints, checked from their definitions."""
    for constraint in constraints:
        levels = [constraint.levels[c] for c in sequence]
        if constraint.max_run is not None:
            for start in range(len(levels) - constraint.max_run):
                if len(set(levels[start:start + constraint.max_run + 1])) == 1:
                    return False
        if constraint.min_distance is not None:
            for i, j in itertools.combinations(range(len(levels)), 2):
                if levels[i] == levels[j] and j - i < constraint.min_distance:
                    return False
    return True


def some_order_exists(counts: Sequence[int], constraints: Sequence[Constraint]) -> bool:
    """Exhaustive: is there any order of the trials that satisfies the constraints?"""
    remaining = list(counts)
    total = sum(counts)
    sequence: list[int] = []

    def extend() -> bool:
        if len(sequence) == total:
            return True
        for condition, left in enumerate(remaining):
            if left and satisfies([*sequence, condition], constraints):
                remaining[condition] -= 1
                sequence.append(condition)
                if extend():
                    return True
                sequence.pop()
                remaining[condition] += 1
        return False

    return extend()


@st.composite
def designs(draw: st.DrawFn) -> tuple[list[int], list[Constraint], int]:
    """A random design: conditions of up to two factors, repetitions and constraints."""
    factor_levels = draw(st.lists(st.integers(1, 3), min_size=1, max_size=2))
    conditions = list(itertools.product(*(range(n) for n in factor_levels)))
    repetitions = draw(st.integers(1, 4))
    constraints = []
    for _ in range(draw(st.integers(1, 2))):
        factor = draw(st.sampled_from([None, *range(len(factor_levels))]))
        levels = tuple(range(len(conditions))) if factor is None else tuple(c[factor] for c in conditions)
        max_run = draw(st.none() | st.integers(1, 3))
        min_distance = draw(st.integers(1, 4) if max_run is None else st.none() | st.integers(1, 4))
        constraints.append(Constraint(levels, max_run, min_distance))
    return [repetitions] * len(conditions), constraints, draw(st.integers(0, 2**32 - 1))


@settings(max_examples=400, deadline=None)
@given(designs())
def test_a_constrained_order_always_satisfies_its_constraints(design: tuple[list[int], list[Constraint],
                                                                            int]) -> None:
    counts, constraints, seed = design
    try:
        order = constrained_order(counts, constraints, np.random.default_rng(seed))
    except OrderError as exc:
        assert "steps" not in str(exc), "small designs never exhaust the search"
        assert not some_order_exists(counts, constraints), f"an order exists, but: {exc}"
        return
    assert Counter(order) == {condition: count for condition, count in enumerate(counts)}
    assert satisfies(order, constraints), order


@settings(max_examples=60, deadline=None)
@given(st.integers(2, 8), st.integers(2, 6), st.integers(0, 2**32 - 1))
def test_tight_constraints_on_larger_designs_are_met(levels: int, repetitions: int, seed: int) -> None:
    # min_distance = levels forces a repeating cycle; the search must still find one.
    constraint = Constraint(tuple(range(levels)), max_run=1, min_distance=levels)
    order = constrained_order([repetitions] * levels, [constraint], np.random.default_rng(seed))
    assert Counter(order) == dict.fromkeys(range(levels), repetitions)
    assert satisfies(order, [constraint])


def test_an_impossible_design_is_refused_for_every_seed_with_the_reason() -> None:
    constraint = Constraint((0, 1), max_run=1)
    for seed in range(5):
        with pytest.raises(OrderError, match="runs of at most 1"):
            constrained_order([4, 2], [constraint], np.random.default_rng(seed))
