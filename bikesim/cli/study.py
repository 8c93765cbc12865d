"""``bikesim batch`` and ``bikesim analyze``: synthetic-rider studies and their statistics."""

from __future__ import annotations

import contextlib
import time
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from bikesim.cli.common import guarded, stderr, stdout
from bikesim.errors import InputError
from bikesim.foundation.outputs import check_output_folder
from bikesim.foundation.text import plural

if TYPE_CHECKING:
    from bikesim.protocol.load import LoadedExperiment
    from bikesim.study.participant import BatchSpec

COVARIATE_HELP = ("A numeric column of the results (a lane number, an age…) to add to the "
                  "mixed-effects model of acceptance and the Cox model of waiting (repeatable).")

def batch(
    file: Annotated[Path, typer.Argument(help="Experiment YAML file with a population.")],
    participants: Annotated[int, typer.Option(
        help="How many synthetic participants to draw from the experiment's population.")],
    workers: Annotated[int, typer.Option(
        help="Local worker processes (one libsumo each); ignored with --scheduler.")] = 1,
    scheduler: Annotated[str | None, typer.Option(
        help="A Dask scheduler, tcp://HOST:PORT, whose workers run with --nthreads 1.")] = None,
    out: Annotated[Path | None, typer.Option(
        help="Batch folder (default: <output.folder>/<experiment>-batch).")] = None,
    mcap: Annotated[str, typer.Option(
        help="Trial files to keep: all, failures (aborted trials) or none.")] = "none",
) -> None:
    """Run every trial of N synthetic participants and write results.parquet, one row per
    trial. Run again after a crash or a kill, it skips the finished participants."""
    guarded(lambda: _batch(file, participants, workers, scheduler, out, mcap))


def _batch(file: Path, participants: int, workers: int, scheduler: str | None, out: Path | None,
           mcap: str) -> None:
    from bikesim.protocol.load import load_experiment
    from bikesim.study.participant import BatchSpec, check_mcap

    if not 1 <= workers <= 256:
        raise InputError("must be from 1 to 256", field="--workers", value=workers, has_value=True)
    loaded = load_experiment(file, population_size=participants)
    experiment = loaded.experiment
    folder = (out if out is not None else Path(experiment.output.folder) / f"{experiment.name}-batch")
    spec = BatchSpec(file.resolve(), participants, check_mcap(mcap), folder.resolve())
    with _batch_folder(spec.out):
        _run_batch(spec, loaded, workers, scheduler)


@contextlib.contextmanager
def _batch_folder(folder: Path) -> Iterator[None]:
    """Hold the batch's folder: a second batch there would run the same participants and
    replace each other's trial files. A batch refused before it wrote anything leaves no
    folder it created."""
    from bikesim.record.session import participant_lock

    check_output_folder(folder, "--out")
    ancestry = [folder, *folder.parents]
    # The folders the lock creates: the batch's own and the parents it lacks.
    created = ancestry[:next(i for i, made in enumerate(ancestry) if made.exists())]
    try:
        with participant_lock(folder, "another bikesim batch is running in this folder; wait "
                                      "for it to end"):
            yield
    except InputError:
        for made in created:  # the batch's folder first, then the parents made for it
            if made.is_dir() and not any(made.iterdir()):
                made.rmdir()
        raise


def _run_batch(spec: BatchSpec, loaded: LoadedExperiment, workers: int, scheduler: str | None
               ) -> None:
    from bikesim.study.batch import plan_batch, run_batch

    experiment = loaded.experiment
    participants = spec.participants
    # A folder of another study, or a scheduler that does not answer, is refused here.
    plan = plan_batch(spec, loaded, scheduler)
    trials = {i: len(loaded.trials_for(pid)) for i, pid in enumerate(experiment.participants)}
    total = sum(trials.values())
    stderr.print(f"{experiment.name}: {plural(participants, 'participant')}, "
                 f"{plural(total, 'trial')}; {len(plan.done)} finished earlier, "
                 f"{len(plan.to_run)} to run on "
                 + (f"Dask at {scheduler}" if scheduler is not None
                    else plural(workers, "local worker")))
    with _TrialProgress(total, sum(trials[i] for i in plan.done)) as progress:
        report = run_batch(spec, workers=workers, loaded=loaded, plan=plan,
                           progress=progress.advance)
    outcomes = ", ".join(f"{count} {outcome}" for outcome, count in sorted(report.outcomes.items()))
    stdout.print(f"ran {plural(report.run, 'participant')} ({plural(report.trials, 'trial')}: "
                 f"{outcomes or 'none'}), "
                 f"skipped {report.skipped} finished earlier, in {report.wall_time:.1f} s")
    if report.unrun:
        stdout.print(f"{plural(report.unrun, 'practice trial')} not run: their blocks' "
                     "criteria were met")
    if report.trials:
        stdout.print(f"{report.trials / report.wall_time:.2f} trials/s; real-time factor "
                     f"{report.simulated_time / report.wall_time:.1f} (simulated s per wall s)")
    stdout.print(f"results: {report.results}")


class _TrialProgress:
    """A batch's progress bar on stderr: trials done of ``total``, their rate and the time
    left; a log file, which gets no live bar, gets a line every 10 s instead."""

    def __init__(self, total: int, completed: int) -> None:
        from rich.progress import (
            BarColumn,
            MofNCompleteColumn,
            Progress,
            TextColumn,
            TimeElapsedColumn,
            TimeRemainingColumn,
        )

        self.bar = Progress(TextColumn("trials"), BarColumn(), MofNCompleteColumn(),
                            TextColumn("{task.fields[rate]}"), TimeElapsedColumn(),
                            TextColumn("ETA"), TimeRemainingColumn(), console=stderr)
        self.task = self.bar.add_task("trials", total=total, completed=completed, rate="")
        self.first = completed
        self.logged = time.monotonic()

    def __enter__(self) -> _TrialProgress:
        self.bar.__enter__()
        return self

    def __exit__(self, *exc: object) -> None:
        self.bar.__exit__(None, None, None)

    def advance(self, count: int) -> None:
        self.bar.advance(self.task, count)
        state = self.bar.tasks[0]
        elapsed = state.elapsed or 0.0
        rate = (state.completed - self.first) / elapsed if elapsed > 0 else 0.0
        self.bar.update(self.task, rate=f"{rate:.2f} trials/s" if rate else "")
        if not stderr.is_terminal and time.monotonic() - self.logged >= 10.0:
            self.logged = time.monotonic()
            left = (state.total or 0) - state.completed
            eta = f", ETA {left / rate:.0f} s" if rate else ""
            stderr.print(f"{state.completed:.0f}/{state.total:.0f} trials, {rate:.2f} trials/s{eta}")


def analyze(
    results: Annotated[Path, typer.Argument(
        help="A batch's results.parquet, or the table of `bikesim review DIR --parquet`.")],
    plot: Annotated[Path | None, typer.Option(
        help="Draw the acceptance curves with their 95 % bands (.png, .pdf or .svg).")] = None,
    by: Annotated[str, typer.Option(
        help="The column whose values are the groups compared.")] = "group",
    power: Annotated[str | None, typer.Option(
        help="Participant counts per group, e.g. 10,20,40: how often the two groups' critical "
             "gaps are told apart at alpha 0.05, resampling these results.")] = None,
    replicates: Annotated[int, typer.Option(help="Resamples per count for --power.")] = 200,
    seed: Annotated[int, typer.Option(help="Seed of the --power resampling.")] = 0,
    practice: Annotated[bool, typer.Option(
        "--practice", help="Include practice trials (left out by default).")] = False,
    json_file: Annotated[Path | None, typer.Option(
        "--json", help="Write every estimate, under stable keys, to this JSON file.")] = None,
    covariate: Annotated[list[str] | None, typer.Option(
        help=COVARIATE_HELP)
    ] = None,
) -> None:
    """Gap acceptance by group: acceptance curves, critical gaps (mixed-effects logistic,
    GEE, Raff, Troutbeck), time to spare, start delay, collisions and the wait at the kerb
    (Kaplan–Meier, log-rank, Cox), with 95 % intervals."""
    guarded(lambda: _analyze(results, plot, by, power, replicates, seed, practice, json_file,
                             covariate or []))


def _analyze(path: Path, plot: Path | None, by: str, power: str | None, replicates: int,
             seed: int, practice: bool, json_file: Path | None, covariates: list[str]) -> None:
    from bikesim.study.report import analysis_tables

    for item in analysis_tables(path, plot=plot, by=by, power=power, replicates=replicates,
                                seed=seed, practice=practice, json_path=json_file,
                                covariates=covariates):
        stdout.print(item)


def report(
    results: Annotated[Path, typer.Argument(
        help="A batch folder or its results.parquet, or the table of `bikesim review DIR --parquet`.")],
    out: Annotated[Path, typer.Option(help="The HTML file to write.")],
    seed: Annotated[int, typer.Option(help="Seed of the mixed model's credible intervals.")] = 0,
    practice: Annotated[bool, typer.Option(
        "--practice", help="Include practice trials (left out by default).")] = False,
    covariate: Annotated[list[str] | None, typer.Option(
        help=COVARIATE_HELP)
    ] = None,
) -> None:
    """One self-contained HTML file with the analysis: figures, tables, methods with their
    citations, the experiment as resolved, versions, seed and what could not be estimated."""
    guarded(lambda: _report(results, out, seed, practice, covariate or []))


def _report(results: Path, out: Path, seed: int, practice: bool, covariates: list[str]) -> None:
    from bikesim.study.html_report import write_report

    stdout.print(f"report: {write_report(results, out, seed=seed, practice=practice, covariates=covariates)}")
