"""``bikesim rig``: choose a Hank gear, replay Powell et al.'s validation on the software rig.

Registered by :mod:`bikesim.cli.app` as ``app.add_typer(rig_app, name="rig")``; errors go
through the one-line handler of :mod:`bikesim.cli.common` (exit 2 for bad input). Heavy
imports wait for the command.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from bikesim.cli.common import guarded, stdout

if TYPE_CHECKING:
    from bikesim.rig.settings import RigFile

rig_app = typer.Typer(no_args_is_help=True,
                      help="Simulator hardware: pedal and handlebar units on the software rig.")


@rig_app.command()
def gear(
    mass: Annotated[str, typer.Option(help="Rider plus bicycle mass to emulate \\[kg].")],
    wheel: Annotated[str, typer.Option(help="Bicycle size: 20in, 24in or 26in.")] = "24in",
) -> None:
    """Pick the Hank hub gear whose flywheel best emulates a rider-plus-bicycle mass."""
    guarded(lambda: _gear(mass, wheel))


def _gear(mass_text: str, wheel: str) -> None:
    from rich.table import Table

    from bikesim.errors import InputError
    from bikesim.rig.hank import hank_bicycle
    from bikesim.rig.pedals.flywheel_drag import FlywheelDragParams, best_gear

    try:
        mass = float(mass_text)
    except ValueError:
        raise InputError("must be a mass in kg, for example 68", field="--mass", value=mass_text,
                         has_value=True) from None
    if not (math.isfinite(mass) and mass > 0):
        raise InputError("must be a positive mass in kg", field="--mass", value=mass_text,
                         has_value=True)
    radius = hank_bicycle(wheel).wheel_radius
    params = FlywheelDragParams()
    chosen, emulated = best_gear(params, mass, radius)
    table = Table("gear", "hub ratio", "overall G", "emulated mass [kg]", "error [kg]",
                  title=f"Hank flywheel (I = {params.flywheel_inertia} kg·m²) on the {wheel} bicycle "
                        f"(r = {radius} m): M = I·(G/r)² + J/r², Powell et al.'s eq. 3.4 "
                        f"(M = Iω²/v², the flywheel alone) plus the rear wheel and drivetrain "
                        f"turning with it (J = {params.drivetrain_inertia:g} kg·m² at the rear "
                        f"axle, fitted to their Table 1)")
    for index in range(1, len(params.hub_ratios) + 1):
        m = params.emulated_mass(radius, index)
        table.add_row(f"{index}{' *' if index == chosen else ''}", f"{params.hub_ratios[index - 1]:.3f}",
                      f"{params.overall_ratio(index):.3f}", f"{m:.2f}", f"{m - mass:+.2f}")
    stdout.print(table)
    error = emulated - mass
    stdout.print(f"best gear: {chosen} (emulated mass {emulated:.2f} kg, residual {error:+.2f} kg, "
                 f"{100 * error / mass:+.1f} %)")


@rig_app.command()
def validate(
    file: Annotated[Path, typer.Argument(help="Rig YAML file with a flywheel_drag pedal unit.")],
    plot: Annotated[Path | None, typer.Option(
        help="Also plot velocity against time beside theory (.png, .pdf or .svg).")] = None,
) -> None:
    """Replay Powell et al.'s validation: constant torques in several gears, as their Table 1."""
    guarded(lambda: _validate(file, plot))


def _validate(file: Path, plot: Path | None) -> None:
    from rich.table import Table

    from bikesim.errors import InputError
    from bikesim.foundation.outputs import check_plot_path
    from bikesim.rig.build import flywheel_params, load_rig_file
    from bikesim.rig.hank import hank_bicycle, plot_runs, replay
    from bikesim.rig.settings import FlywheelDragSettings

    if plot is not None:
        check_plot_path(plot)
    rig = load_rig_file(file)
    pedal = rig.rig.pedal
    if not isinstance(pedal, FlywheelDragSettings):
        raise InputError("must be a flywheel_drag unit: the validation replays Powell et al.'s "
                         "flywheel experiment", file=file, field="rig.pedal")
    params = flywheel_params(pedal)
    runs = _runs(file, rig, len(params.hub_ratios))
    results = replay(params, hank_bicycle(rig.validation.wheel), runs,
                     duration=rig.validation.duration)
    timing = params.timing
    table = Table("Gear", "Torque [N·m]", "a0 theory [m/s²]", "a0 simulated", "a0 error [%]",
                  "vt theory [m/s]", "vt simulated", "vt error [%]",
                  title=f"{file}: constant input torque on the software Hank rig "
                        f"({rig.validation.wheel}, loop {timing.loop_period * 1e3:g} ms, latency "
                        f"{timing.latency * 1e3:g} ms, {params.encoder_counts} counts; fit "
                        f"v = a·tanh(b·t), Powell et al. Table 1)")
    for run in results:
        table.add_row(str(run.gear), f"{run.torque:.3f}", f"{run.a0_theory:.4f}", f"{run.a0_simulated:.4f}",
                      f"{run.a0_error_pct:+.2f}", f"{run.vt_theory:.3f}", f"{run.vt_simulated:.3f}",
                      f"{run.vt_error_pct:+.2f}")
    stdout.print(table)
    if plot is not None:
        plot_runs(results, str(plot))
        stdout.print(f"plot: {plot}")


def _runs(file: Path, rig: RigFile, gears: int) -> tuple[tuple[int, float], ...]:
    """The (gear, torque [N·m]) runs to replay: the file's, or Powell et al.'s Table 1."""
    from bikesim.errors import InputError
    from bikesim.rig.hank import TABLE_1_RUNS

    listed = rig.validation.runs
    runs = TABLE_1_RUNS if listed is None else tuple((r.gear, r.torque) for r in listed)
    for number, (gear_index, _) in enumerate(runs):
        if gear_index > gears:
            raise InputError(f"gear {gear_index} is out of range: the hub has gears 1 to {gears}",
                             file=file, field=f"validation.runs.{number}.gear")
    return runs
