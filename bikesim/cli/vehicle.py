"""``bikesim vehicle``: look at a vehicle model before simulating it."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.table import Table

from bikesim.cli.common import guarded, stdout
from bikesim.foundation.outputs import check_plot_path

vehicle_app = typer.Typer(no_args_is_help=True, help="Look at a vehicle model before simulating it.")


@vehicle_app.command()
def stability(
    preset: Annotated[str, typer.Argument(help="A bicycle preset, e.g. Meijaard2007.")],
    speeds: Annotated[str, typer.Option(help="Speeds FIRST:LAST:STEP \\[m/s].")] = "0:10:0.5",
    plot: Annotated[Path | None, typer.Option(
        help="Also plot real and imaginary parts against speed (.png, .pdf or .svg).")] = None,
) -> None:
    """Print a bicycle's eigenvalues against speed, its weave and capsize speeds."""
    guarded(lambda: _stability(preset, speeds, plot))


def _stability(name: str, speeds_text: str, plot: Path | None) -> None:
    from bikesim.vehicles.stability import (
        parse_speeds,
        plot_stability,
        preset,
        stability_table,
    )

    preset(name)
    speeds = parse_speeds(speeds_text)
    if plot is not None:
        check_plot_path(plot)
    table = stability_table(name, speeds)
    rows = Table("v [m/s]", *(f"λ{i} [1/s]" for i in range(1, 5)),
                 title=f"{name}: eigenvalues of the linearised Whipple model (Meijaard et al. 2007)")
    for v, eigs in zip(table.speeds, table.eigenvalues, strict=True):
        rows.add_row(f"{v:g}", *(_complex(e) for e in eigs))
    stdout.print(rows)
    stdout.print(f"weave speed: {_speed(table.weave_speed)}")
    stdout.print(f"capsize speed: {_speed(table.capsize_speed)}")
    stable = ("none" if table.self_stable is None
              else f"{table.self_stable[0]:.7f} to {table.self_stable[1]:.7f} m/s")
    stdout.print(f"self-stable: {stable}")
    if plot is not None:
        plot_stability(table, plot)
        stdout.print(f"plot: {plot}")


def _complex(value: complex) -> str:
    if value.imag == 0:
        return f"{value.real:.14f}"
    return f"{value.real:.14f} {'+' if value.imag > 0 else '-'} {abs(value.imag):.14f}i"


def _speed(value: float) -> str:
    return "not reached below 30 m/s" if value != value else f"{value:.7f} m/s"
