"""``bikesim review``: a trial's summary and events, or one row per trial of a folder, read
back from the files alone."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.table import Table

from bikesim.cli.common import guarded, stderr, stdout
from bikesim.errors import BikesimError, InputError
from bikesim.foundation.outputs import check_output_folder, check_plot_path
from bikesim.foundation.text import plural


def review(
    trial: Annotated[Path, typer.Argument(
        help="A trial-NNN.mcap file, or a folder searched recursively for them.")],
    plot: Annotated[Path | None, typer.Option(
        help="Draw the trial's time–space diagram, speed and torques (.png, .pdf or .svg).")] = None,
    export: Annotated[Path | None, typer.Option(
        help="Write one table per channel (bike_state.parquet, …) into this folder.")] = None,
    table_format: Annotated[str | None, typer.Option(
        "--format", help="Format of --export: parquet (default) or csv.")] = None,
    csv: Annotated[Path | None, typer.Option(
        help="Also write the one-row-per-trial table to this new CSV file.")] = None,
    parquet: Annotated[Path | None, typer.Option(
        help="Also write the one-row-per-trial table to this new Parquet file.")] = None,
) -> None:
    """Print a trial's summary and events, or one row per trial of a folder, read back from
    the files alone."""
    guarded(lambda: _review(trial, plot=plot, export=export, table_format=table_format, csv=csv,
                             parquet=parquet))


def _review(path: Path, *, plot: Path | None = None, export: Path | None = None,
            table_format: str | None = None, csv: Path | None = None,
            parquet: Path | None = None) -> None:
    # Every option is checked before any file is read or written.
    fmt = _checked_format(path, plot, export, table_format, csv, parquet)
    views, damaged = _review_folder(path) if path.is_dir() else ([_review_file(path, plot, export,
                                                                              fmt)], [])
    if damaged:
        # The good trials are printed; a table without the damaged ones would pass for the
        # whole folder, so none is written.
        for option, target in (("--csv", csv), ("--parquet", parquet)):
            if target is not None:
                stdout.print(f"{option} {target} not written: "
                             f"{plural(len(damaged), 'damaged trial file')} would be missing from it")
        for error in damaged:
            stderr.print(f"bikesim: error: {error}")
        raise typer.Exit(2)
    if csv is not None or parquet is not None:
        from bikesim.review.export import write_table
        from bikesim.review.folder import trials_table

        table = trials_table(views)
        if csv is not None:
            write_table(table, csv, "csv")
            stdout.print(f"trials table: {csv}")
        if parquet is not None:
            write_table(table, parquet, "parquet")
            stdout.print(f"trials table: {parquet}")


def _checked_format(path: Path, plot: Path | None, export: Path | None, table_format: str | None,
                    csv: Path | None, parquet: Path | None) -> str:
    """The --export format, once every option of ``bikesim review`` is known to be usable."""
    from bikesim.foundation.outputs import check_new_file
    from bikesim.review.export import check_format

    if path.is_dir():
        for option, value in (("--plot", plot), ("--export", export), ("--format", table_format)):
            if value is not None:
                raise InputError(f"{option} takes one trial file, not a folder", file=path)
    if table_format is not None and export is None:
        raise InputError("goes with --export", field="--format", value=table_format,
                         has_value=True)
    fmt = check_format(table_format if table_format is not None else "parquet")
    if plot is not None:
        check_plot_path(plot)
    if export is not None:
        check_output_folder(export, "--export")
    for option, target in (("--csv", csv), ("--parquet", parquet)):
        if target is not None:
            check_new_file(target, option)
    return fmt


def _review_file(path: Path, plot: Path | None, export: Path | None, fmt: str) -> Any:
    """Print one trial; draw and export it when asked. Returns its TrialView."""
    from bikesim.review.trial import open_trial

    view = open_trial(path)
    meta = view.metadata
    if export is not None:
        from bikesim.review.export import check_format, export_targets

        export_targets(view, export, check_format(fmt))  # an earlier export's files: refused now
    _print_summary(path, meta, view.summary, view.events)  # all checked before printing
    if plot is not None:
        from bikesim.review.plot import plot_trial

        plot_trial(view, plot)
        stdout.print(f"plot: {plot}")
    if export is not None:
        from bikesim.review.export import check_format, export_tables

        written = export_tables(view, export, check_format(fmt))
        stdout.print(f"exported {plural(len(written), 'table')} to {export}: "
                     f"{', '.join(p.name for p in written)}")
    return view


def _print_summary(path: Path, meta: dict[str, Any], summary: dict[str, Any],
                   logged: list[dict[str, Any]]) -> None:
    """A trial's results row, its gaps, closest approaches, fidelity, collisions and events."""
    from bikesim.review import tables

    stdout.print(f"{path}: experiment {meta.get('experiment', '?')}, participant "
                 f"{meta.get('participant', '?')}, trial {meta.get('trial_index', '?')}, "
                 f"seed {meta.get('seed', '?')}, {meta.get('sumo_version', '?')}")
    measures = tables.file_measures(meta)
    stdout.print(_table(tables.result_columns(measures), [tables.result_row(
        int(meta.get("trial_index", 0)), summary, meta, measures)]))
    stdout.print(_table(tables.GAP_COLUMNS, tables.gap_rows(summary),
                        "lags and gaps at the conflict points [s]"))
    stdout.print(_table(tables.CLOSEST_COLUMNS, tables.closest_rows(summary),
                        "closest approach per lane, from the bicycle starting"))
    fidelity = tables.fidelity_rows(summary)
    if fidelity:
        stdout.print(_table(tables.FIDELITY_COLUMNS, fidelity, "rig and platform fidelity"))
    shown = tables.display_rows(summary)
    if shown:
        stdout.print(_table(tables.DISPLAY_COLUMNS, shown, "the participant's view"))
    collisions = tables.collision_rows(summary)
    if collisions:
        stdout.print(_table(tables.COLLISION_COLUMNS, collisions, "collisions"))
    else:
        stdout.print("collisions: none (neither bikesim's footprints nor SUMO report one)")
    # A vehicle's index in the file counts from 0; its id shows its number from 1.
    stdout.print(_table(("t [s]", "event", "details"), [
        (f"{event['t']:.3f}", event["kind"],
         ", ".join(f"{k}={_brief(v)}" for k, v in event.items()
                   if k not in {"kind", "t"} and v is not None
                   and not (k == "index" and "vehicle" in event)))
        for event in logged], "events"))


def _table(columns: Sequence[str], rows: Iterable[Sequence[str]], title: str | None = None) -> Table:
    table = Table(*columns, title=title)
    for row in rows:
        table.add_row(*row)
    return table


def _review_folder(folder: Path) -> tuple[list[Any], list[BikesimError]]:
    """Print one row per finished trial under ``folder``. Returns their TrialViews, and why
    each damaged trial file could not be read."""
    from bikesim.review.folder import find_trials, open_readable_trials
    from bikesim.review.tables import folder_columns, folder_measures, folder_row

    files = find_trials(folder)
    if not files.finished:
        raise InputError("holds no finished trial files (trial-*.mcap)"
                         + (f"; {len(files.partial)} unfinished (.partial)" if files.partial else ""),
                         file=folder)
    views, damaged = open_readable_trials(files.finished)
    if views:
        measures = folder_measures(view.metadata for view in views)
        table = Table(*folder_columns(measures), title=f"{folder}: {plural(len(views), 'trial')}")
        for view in views:
            table.add_row(*folder_row(view.metadata, view.summary, measures))
        stdout.print(table)
    if files.partial:
        stdout.print(f"skipped {plural(len(files.partial), 'unfinished trial file')} (.partial): "
                     + ", ".join(str(p) for p in files.partial))
    return views, list(damaged)


def _brief(value: Any) -> str:
    return f"{value:.3f}" if isinstance(value, float) else str(value)
