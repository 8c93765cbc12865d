"""Eigenvalues against speed for a bicycle preset: what ``bikesim vehicle stability`` shows.

Researchers check a bicycle they plan to simulate the way Meijaard et al. (2007,
doi:10.1098/rspa.2007.1857, Fig. 3) present the benchmark: the real and
imaginary parts of the four eigenvalues of the linearised Whipple model against
forward speed, with the weave and capsize speeds that bound the self-stable range.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from bikesim.errors import InputError
from bikesim.vehicles.whipple import (
    PRESETS,
    ComplexArray,
    FloatArray,
    WhippleParams,
    critical_speeds,
    eigenvalues,
    self_stable_speed_range,
)

MAX_SPEED_POINTS = 100_001  # a finer grid than this is a typo, not a study


@dataclass(frozen=True, slots=True)
class StabilityTable:
    """The eigenvalues [1/s] of one preset at each speed [m/s] (rows sorted as
    :func:`bikesim.vehicles.whipple.eigenvalues` sorts them), and its critical speeds
    [m/s]: weave, capsize (nan when not reached below 30 m/s) and the self-stable range."""

    preset: str
    speeds: FloatArray
    eigenvalues: ComplexArray
    weave_speed: float
    capsize_speed: float
    self_stable: tuple[float, float] | None


def parse_speeds(text: str) -> FloatArray:
    """``FIRST:LAST:STEP`` [m/s] → the speeds FIRST, FIRST+STEP, … up to and including LAST
    (within STEP/1e6)."""
    parts = text.split(":")
    try:
        start, stop, step = (float(part) for part in parts)
    except ValueError:
        raise InputError("must be FIRST:LAST:STEP in m/s, for example 0:10:0.5", field="--speeds",
                         value=text, has_value=True) from None
    if not all(math.isfinite(x) for x in (start, stop, step)):
        raise InputError("FIRST, LAST and STEP must be finite", field="--speeds", value=text,
                         has_value=True)
    if start < 0 or stop < start:
        raise InputError("needs 0 <= FIRST <= LAST", field="--speeds", value=text, has_value=True)
    if step <= 0:
        raise InputError("STEP must be > 0", field="--speeds", value=text, has_value=True)
    count = math.floor((stop - start) / step * (1 + 1e-6)) + 1
    if count > MAX_SPEED_POINTS:
        raise InputError(f"gives {count} speeds; at most {MAX_SPEED_POINTS} are allowed",
                         field="--speeds", value=text, has_value=True)
    return start + step * np.arange(count, dtype=np.float64)


def preset(name: str) -> WhippleParams:
    """The Whipple parameter preset called ``name``; a clear error lists the others."""
    try:
        return PRESETS[name]
    except KeyError:
        raise InputError(f"is not a bicycle preset; choose one of {', '.join(PRESETS)}",
                         field="PRESET", value=name, has_value=True) from None


def stability_table(name: str, speeds: FloatArray) -> StabilityTable:
    """Eigenvalues of preset ``name`` at ``speeds`` and its critical speeds."""
    params = preset(name)
    eigs = np.array([eigenvalues(params, float(v)) for v in speeds], dtype=np.complex128)
    weave, capsize = critical_speeds(params)
    return StabilityTable(name, speeds, eigs.reshape(len(speeds), 4), weave, capsize,
                          self_stable_speed_range(params))


def plot_stability(table: StabilityTable, path: Path) -> None:
    """Write the real (solid) and imaginary (dashed) parts against speed to ``path``
    (PNG, PDF or SVG, by its suffix), shading the self-stable range, as Meijaard et al.
    2007 Fig. 3 does."""
    # Imported here: matplotlib takes longer to import than the rest of the command.
    import matplotlib

    matplotlib.use("Agg")  # files only; a study machine may have no display
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(figsize=(7.0, 4.5), layout="constrained")
    speeds, eigs = table.speeds, table.eigenvalues
    for column in range(eigs.shape[1]):
        axes.plot(speeds, eigs[:, column].real, color="black", linewidth=1.2,
                  label="real part" if column == 0 else None)
    # Only the upper member of each complex pair: the lower is its mirror image.
    imaginary = np.where(eigs.imag > 0, eigs.imag, np.nan)
    label: str | None = "imaginary part"
    for column in range(eigs.shape[1]):
        if np.isfinite(imaginary[:, column]).any():
            axes.plot(speeds, imaginary[:, column], color="tab:blue", linestyle="--",
                      linewidth=1.2, label=label)
            label = None
    if table.self_stable is not None:
        low, high = table.self_stable
        axes.axvspan(low, high, color="tab:green", alpha=0.12,
                     label=f"self-stable {low:.3f}–{high:.3f} m/s")
    axes.axhline(0.0, color="grey", linewidth=0.6)
    axes.set_xlim(float(speeds[0]), float(speeds[-1]))
    axes.set_ylim(-10.0, 10.0)
    axes.set_xlabel("forward speed v [m/s]")
    axes.set_ylabel("eigenvalue [1/s]")
    axes.set_title(f"{table.preset}: linearised Whipple model (Meijaard et al. 2007)")
    axes.legend(loc="lower left", fontsize="small")
    try:
        figure.savefig(path, dpi=150)
    except (OSError, ValueError) as exc:
        raise InputError(f"cannot write the plot ({exc})", field="--plot", value=str(path),
                         has_value=True) from None
    finally:
        plt.close(figure)
