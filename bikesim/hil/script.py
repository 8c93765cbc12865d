"""A scripted rider: what a person on the rig does, as a table of time against controls.

A script is a CSV file with a header and the columns of :data:`SCRIPT_COLUMNS`: time [s]
since the trial's start, strictly increasing; pedal_torque [N·m at the crank];
front_brake and rear_brake, the levers [0..1]; handlebar_angle [rad, positive to the
left]. Between rows the controls are interpolated linearly; before the first row they
are the first row's and after the last the last row's. Lines starting with ``#`` are
comments.

The same script drives the virtual rig (``bikesim virtual-rig --rider FILE``), which
measures it with the rig's sensors and sends it over the link, and
:class:`~bikesim.hil.component.ScriptedRider` in a simulated trial, which puts it on the
bus directly: a real-time trial against the virtual rig and a simulated one then differ
only by the link.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Final

import numpy as np
import numpy.typing as npt

from bikesim.errors import InputError

SCRIPT_COLUMNS: Final = ("time", "pedal_torque", "front_brake", "rear_brake", "handlebar_angle")

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class RiderControls:
    """The rider's controls at one instant: pedal_torque [N·m at the crank]; front_brake and
    rear_brake levers [0..1]; handlebar_angle [rad] and handlebar_rate [rad/s]."""

    pedal_torque: float
    front_brake: float
    rear_brake: float
    handlebar_angle: float
    handlebar_rate: float


class RiderScript:
    """Controls against time: ``times`` [s], strictly increasing, and ``values`` (one row per
    time, the columns of :data:`SCRIPT_COLUMNS` after time)."""

    def __init__(self, times: FloatArray, values: FloatArray) -> None:
        if times.ndim != 1 or values.shape != (times.size, len(SCRIPT_COLUMNS) - 1) or times.size == 0:
            raise ValueError("a script needs one row of values per time, at least one row")
        if np.any(np.diff(times) <= 0):
            raise ValueError("script times must increase strictly")
        self.times = times
        self.values = values
        slopes = np.diff(values[:, 3]) / np.diff(times) if times.size > 1 else np.zeros(0)
        self._angle_slopes = slopes

    def at(self, t: float) -> RiderControls:
        """The controls at ``t`` [s] since the trial's start."""
        times = self.times
        i = int(np.searchsorted(times, t, side="right"))
        if i == 0 or i == times.size:
            row = self.values[0 if i == 0 else -1]
            return RiderControls(float(row[0]), float(row[1]), float(row[2]), float(row[3]), 0.0)
        t0, t1 = times[i - 1], times[i]
        w = (t - t0) / (t1 - t0)
        row = (1.0 - w) * self.values[i - 1] + w * self.values[i]
        return RiderControls(float(row[0]), float(row[1]), float(row[2]), float(row[3]),
                             float(self._angle_slopes[i - 1]))

    @classmethod
    def push_off(cls, go_after: float, pedal_torque: float) -> RiderScript:
        """A rider who waits ``go_after`` [s] and then pushes ``pedal_torque`` [N·m] steadily,
        brakes off, the bar straight: the virtual rig's synthetic rider."""
        zeros = [0.0, 0.0, 0.0, 0.0]
        times = np.array([0.0, go_after, go_after + 1e-3]) if go_after > 0 else np.array([0.0])
        rows = [zeros, zeros, [pedal_torque, 0.0, 0.0, 0.0]] if go_after > 0 else [
            [pedal_torque, 0.0, 0.0, 0.0]]
        return cls(times, np.array(rows, dtype=float))


def load_script(path: Path) -> RiderScript:
    """The script in the CSV file ``path``; a bad file is an :class:`InputError` naming the
    file, the line, the column and the value."""
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise InputError(f"cannot read the rider script: {exc.strerror or exc}", file=path) from None
    lines = [(n, line) for n, line in enumerate(text.splitlines(), start=1)
             if line.strip() and not line.lstrip().startswith("#")]
    if not lines:
        raise InputError(f"the rider script is empty; it needs a header {','.join(SCRIPT_COLUMNS)} "
                         "and at least one row", file=path)
    header_line, header = lines[0]
    columns = tuple(name.strip() for name in next(csv.reader([header])))
    if columns != SCRIPT_COLUMNS:
        raise InputError(f"the header must be {','.join(SCRIPT_COLUMNS)}", file=path,
                         line=header_line, value=header, has_value=True)
    if len(lines) == 1:
        raise InputError("the rider script has a header but no rows", file=path)
    times: list[float] = []
    rows: list[list[float]] = []
    for number, line in lines[1:]:
        cells = next(csv.reader([line]))
        if len(cells) != len(SCRIPT_COLUMNS):
            raise InputError(f"expected {len(SCRIPT_COLUMNS)} values, found {len(cells)}",
                             file=path, line=number, value=line, has_value=True)
        numbers: list[float] = []
        for name, cell in zip(SCRIPT_COLUMNS, cells, strict=True):
            try:
                value = float(cell)
            except ValueError:
                value = math.nan
            if not math.isfinite(value):
                raise InputError("must be a finite number", file=path, line=number, field=name,
                                 value=cell.strip(), has_value=True)
            if name in ("front_brake", "rear_brake") and not 0.0 <= value <= 1.0:
                raise InputError("a brake lever is from 0 (released) to 1 (fully pulled)",
                                 file=path, line=number, field=name, value=value, has_value=True)
            numbers.append(value)
        if times and numbers[0] <= times[-1]:
            raise InputError(f"times must increase strictly (the row before is at {times[-1]:g} s)",
                             file=path, line=number, field="time", value=numbers[0], has_value=True)
        times.append(numbers[0])
        rows.append(numbers[1:])
    return RiderScript(np.array(times), np.array(rows))
