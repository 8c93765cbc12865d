"""The ``bikesim`` command: its verbs, registered in one place.

Each verb is a thin typer command (``validate``, ``plan``, ``recover`` and ``schema`` here;
the others in :mod:`.run`, :mod:`.study`, :mod:`.review`, :mod:`.view`, :mod:`.vehicle`
and :mod:`.rig`) over the layer that does the work. Every :class:`BikesimError` becomes one line on stderr
and exit code 2 (bad input) or 1 (failure while running), without a traceback unless
``--debug`` (:mod:`.common`).
"""

from __future__ import annotations

import signal
import sys
from pathlib import Path
from typing import Annotated, NoReturn

import typer

from bikesim.cli.common import OneLineUsageErrors, guarded, options, stderr, stdout
from bikesim.cli.review import review
from bikesim.cli.rig import rig_app
from bikesim.cli.run import run, virtual_rig
from bikesim.cli.study import analyze, batch, report
from bikesim.cli.vehicle import vehicle_app
from bikesim.cli.view import view
from bikesim.foundation.outputs import check_output_folder
from bikesim.foundation.text import plural
from bikesim.session.runner import STOPPING_SIGNALS, Terminated, stop_once

app = typer.Typer(add_completion=False, no_args_is_help=True, cls=OneLineUsageErrors,
                  help="Traffic-crossing experiments on riding simulators, in lockstep with SUMO.")


@app.callback()
def _options(debug: Annotated[bool, typer.Option("--debug", help="Show tracebacks.")] = False,
             ) -> None:
    options.debug = debug


def validate(file: Annotated[Path, typer.Argument(help="Experiment YAML file.")]) -> None:
    """Check an experiment file (and build its network) without running anything."""
    def action() -> None:
        from bikesim.protocol.load import load_experiment

        loaded = load_experiment(file)
        experiment = loaded.experiment
        stdout.print(f"{file}: ok — experiment {experiment.name}, {plural(len(loaded.trials), 'trial')}, "
                     f"{plural(len(experiment.participants), 'participant')}, scenario "
                     f"{loaded.scenario.name} "
                     f"({', '.join(c.name for c in loaded.scenario.crossings)})")
    guarded(action)


def plan(
    file: Annotated[Path, typer.Argument(help="Experiment YAML file.")],
    participant: Annotated[str | None, typer.Option(
        help="Participant id from the experiment (default: the first listed).")] = None,
    everyone: Annotated[bool, typer.Option("--all", help="Every participant's plan.")] = False,
    csv: Annotated[Path | None, typer.Option(
        help="Write the plan to this new CSV file, one row per trial, instead of printing it.")] = None,
) -> None:
    """Print a participant's full trial list: block, trial, conditions and each lane's stream."""
    def action() -> None:
        from bikesim.protocol.plan_table import plan_command

        for line in plan_command(file, participant, everyone, csv):
            stdout.print(line)
    guarded(action)


def recover(
    partial: Annotated[Path, typer.Argument(help="A trial-NNN.mcap.partial left by a crash.")],
    out: Annotated[Path | None, typer.Option(
        help="Where to write the recovered trial (default: its final name, trial-NNN.mcap).")
    ] = None,
) -> None:
    """Turn the readable part of a crashed trial's .partial file into a complete trial file
    (a .partial the writer finished is copied unchanged, with its recorded outcome)."""
    def action() -> None:
        from bikesim.record.recover import recover as recover_file

        stdout.print(recover_file(partial, out).describe())
    guarded(action)


def schema(
    out: Annotated[Path, typer.Option(
        help="Folder to write experiment.schema.json (and protocol.schema.json) into.")] = Path("."),
) -> None:
    """Write the JSON Schema (draft 2020-12) of experiment and protocol files, for editors."""
    def action() -> None:
        from bikesim.protocol.schema import write_schemas

        check_output_folder(out, "--out")
        for path in write_schemas(out):
            stdout.print(f"{path}")
    guarded(action)


# In the order `bikesim --help` lists them.
app.command()(validate)
app.command()(plan)
app.command()(run)
app.command("virtual-rig")(virtual_rig)
app.command()(batch)
app.command()(analyze)
app.command()(report)
app.command()(recover)
app.command()(schema)
app.command()(review)
app.command()(view)
app.add_typer(vehicle_app, name="vehicle")
app.add_typer(rig_app, name="rig")


def _terminated_by(exc: BaseException) -> Terminated | None:
    """The :class:`Terminated` that ``exc`` comes of, if any: typer ends every
    KeyboardInterrupt with exit code 130, raised from it."""
    seen: set[int] = set()
    cause: BaseException | None = exc
    while cause is not None and id(cause) not in seen:
        if isinstance(cause, Terminated):
            return cause
        seen.add(id(cause))
        cause = cause.__cause__ or cause.__context__
    return None


def _exit_terminated(stop: Terminated) -> NoReturn:
    stderr.print(f"bikesim: {stop}; finished trial files are kept")
    sys.exit(128 + stop.signum)  # the shell's code for a process ended by that signal


def main() -> None:
    # SIGTERM (a lab PC shutting down, a job scheduler, `timeout`) and SIGHUP (the terminal
    # closed) are taken as Ctrl-C, so that the running trial's file is finished (aborted) and
    # kept: Python's default would end the process at once and leave the trial's .partial.
    # The exit code stays the signal's, 128 + its number.
    for number in STOPPING_SIGNALS:
        signal.signal(number, stop_once)
    try:
        app()
    except Terminated as stop:
        _exit_terminated(stop)
    except KeyboardInterrupt:
        stderr.print("bikesim: interrupted; finished trial files are kept")
        sys.exit(130)
    except SystemExit as exc:
        by_signal = _terminated_by(exc) if exc.code == 130 else None
        if by_signal is not None:
            _exit_terminated(by_signal)
        raise
