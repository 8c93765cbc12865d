"""One float64 buffer for all of a unit's parameters, one for all of its state.

Calling a compiled kernel costs about 0.1 µs per array argument; a unit with seven arrays
would spend most of its tick on the call. So each unit packs its parts into one buffer (a
header of part boundaries, then the parts) and its kernel takes the part views out with
:func:`part`, which costs nothing. The Python side keeps numpy views of the same parts.
A unit names its parts once, in a :func:`~bikesim.foundation.layout.numbered` layout that
both :func:`pack_parts` and its kernel's ``part(P, PARTS.motor)`` read: a NamedTuple of the
part names in order (the ones several units share are below). A state buffer's ``out`` and
``stats`` follow its own parts (:class:`bikesim.rig.unit.RigUnit`).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from bikesim.foundation.jit import kernel
from bikesim.foundation.layout import names

FloatArray = npt.NDArray[np.float64]


class UnitOnly(NamedTuple):
    """A buffer of the unit's own vector alone."""

    unit: int


class UnitAndMotor(NamedTuple):
    """The unit's own vector, then its motor's."""

    unit: int
    motor: int


class UnitAndDelay(NamedTuple):
    """The unit's own vector, then its actuation delay line."""

    unit: int
    delay: int


def pack(parts: Sequence[FloatArray]) -> tuple[FloatArray, list[FloatArray]]:
    """A buffer holding ``parts`` (copied) and a view of each part in it."""
    count = len(parts)
    header = 1 + count + 1
    sizes = [int(p.shape[0]) for p in parts]
    buffer = np.zeros(header + sum(sizes))
    buffer[0] = count
    start = header
    views = []
    for index, (values, size) in enumerate(zip(parts, sizes, strict=True)):
        buffer[1 + index] = start
        buffer[start:start + size] = values
        views.append(buffer[start:start + size])
        start += size
    buffer[1 + count] = start
    return buffer, views


def pack_parts(layout: tuple[int, ...], *, then: Sequence[FloatArray] = (),
               **parts: FloatArray) -> tuple[FloatArray, list[FloatArray]]:
    """:func:`pack` of ``parts`` by name, in the order the numbered ``layout`` gives them,
    followed by the parts ``then``."""
    order = names(layout)
    if set(parts) != set(order):
        raise TypeError(f"{type(layout).__name__}: parts {sorted(parts)}, laid out {list(order)}")
    return pack([*(parts[name] for name in order), *then])


@kernel
def part(buffer: FloatArray, index: int) -> FloatArray:
    """The view of part ``index`` of a packed buffer."""
    return buffer[int(buffer[1 + index]):int(buffer[2 + index])]


@kernel
def out_part(state: FloatArray, parts: tuple[int, ...]) -> FloatArray:
    """The view of a rig unit's outputs ``out`` in its state buffer: the part after its own
    ``parts`` (:meth:`bikesim.rig.unit.RigUnit._load_state` puts it there)."""
    return part(state, len(parts))


@kernel
def stats_part(state: FloatArray, parts: tuple[int, ...]) -> FloatArray:
    """The view of a rig unit's fidelity sums ``stats``, the part after ``out``."""
    return part(state, len(parts) + 1)
