"""The compiled max and min are Python's, signed zeros included."""

from __future__ import annotations

import math

from hypothesis import given, settings
from hypothesis import strategies as st

from bikesim.foundation.jit import larger, smaller

FLOATS = st.floats(allow_nan=False) | st.sampled_from([0.0, -0.0])


def same_bits(a: float, b: float) -> bool:
    return a == b and math.copysign(1.0, a) == math.copysign(1.0, b)


@settings(deadline=None)  # the first call compiles the kernels
@given(FLOATS, FLOATS)
def test_larger_and_smaller_are_pythons_max_and_min(a: float, b: float) -> None:
    assert same_bits(larger(a, b), max(a, b))
    assert same_bits(smaller(a, b), min(a, b))


def test_a_tie_of_signed_zeros_keeps_the_first_as_python_does() -> None:
    assert math.copysign(1.0, larger(-0.0, 0.0)) == -1.0 == math.copysign(1.0, max(-0.0, 0.0))
    assert math.copysign(1.0, smaller(0.0, -0.0)) == 1.0 == math.copysign(1.0, min(0.0, -0.0))
