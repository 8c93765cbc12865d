"""A batch's worker side: one participant's trials, run in a worker process.

Every worker process, local or Dask, imports this module and runs
:func:`run_participant` once per participant it is given. It imports what a trial needs
and no more (not pandas or pyarrow, which only the driver in :mod:`bikesim.study.batch`
uses to write the results): every worker pays for its imports before its first trial,
a start-up cost that does not shrink with more workers and so counts against the batch's
scaling.
"""

from __future__ import annotations

import os
import shutil
import signal
import tempfile
import threading
import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from bikesim.errors import InputError
from bikesim.protocol.load import LoadedExperiment, load_experiment
from bikesim.protocol.schedule import practice_left
from bikesim.record.mcap import partial_path
from bikesim.record.resume import trial_name
from bikesim.review.record import summary_record
from bikesim.session.runner import orphaned

McapMode = Literal["all", "failures", "none"]
MCAP_MODES: tuple[McapMode, ...] = ("all", "failures", "none")
FAILED_OUTCOMES = frozenset({"aborted", "error"})
"""Outcomes of a trial that did not run to its end (``--mcap failures`` keeps their files)."""


def check_mcap(value: str) -> McapMode:
    """``--mcap``, checked."""
    for mode in MCAP_MODES:
        if value == mode:
            return mode
    raise InputError(f"must be one of {', '.join(MCAP_MODES)}", field="--mcap", value=value,
                     has_value=True)


@dataclass(frozen=True)
class BatchSpec:
    """What every worker needs: the experiment file (absolute, seen by every worker), how
    many participants the population gives, which trial files to keep, and the batch
    folder (absolute; for kept trial files, seen by every worker too)."""

    experiment: Path
    participants: int
    mcap: McapMode
    out: Path


@dataclass(frozen=True)
class ParticipantRows:
    """One participant's results: a row per trial, and the time its trials took [s]."""

    index: int
    participant: str
    rows: list[dict[str, Any]]
    plan_sha256: str
    wall_time: float
    simulated_time: float
    unrun: int = 0
    """Planned trials left unrun: an adaptive practice block's after its criterion was met."""


_loaded: dict[tuple[Path, int], LoadedExperiment] = {}
_sumo_lock = threading.Lock()


def loaded_experiment(spec: BatchSpec) -> LoadedExperiment:
    """The batch's experiment, loaded once per worker process."""
    key = (spec.experiment, spec.participants)
    if key not in _loaded:
        _loaded[key] = load_experiment(spec.experiment, population_size=spec.participants)
    return _loaded[key]


def run_participant_locally(spec: BatchSpec, index: int) -> ParticipantRows:
    """:func:`run_participant` in a worker of a local pool. Stopped because the batch's
    process died (:func:`bikesim.session.runner.stop_trials_once`), the worker ends once the
    trial's file is finished: nothing would take its result, and the pool's queue, whose
    ends every worker holds too, would never tell it that the batch is gone."""
    try:
        return run_participant(spec, index)
    except KeyboardInterrupt:
        if orphaned():
            os._exit(128 + signal.SIGTERM)
        raise


def run_participant(spec: BatchSpec, index: int) -> ParticipantRows:
    """Run every trial of participant ``index`` (from 0) but those an adaptive practice
    block's met criterion leaves, as a session does (:func:`practice_left`); a trial that
    fails is a row with outcome ``error`` and its reason, and the participant goes on with
    the next trial."""
    from bikesim.session.trial import run_trial

    loaded = loaded_experiment(spec)
    pid = loaded.experiment.participants[index]
    person = loaded.people[index]
    ridden = loaded.for_participant(pid)
    kept = spec.out / "trials" / pid
    # An earlier run of this participant that was cut short left files the new run replaces.
    shutil.rmtree(kept, ignore_errors=True)
    rows = []
    started = time.perf_counter()
    simulated = 0.0
    plans = loaded.trials_for(pid)
    outcomes: dict[int, str] = {}
    left: dict[int, int] = {}
    with tempfile.TemporaryDirectory(prefix="bikesim-batch-") as scratch:
        for plan in plans:
            if plan.index in left:
                continue  # an adaptive practice block whose criterion was met ends here
            name = trial_name(plan.index)
            # none: no file at all (and no recording, the cheapest trial); failures: a
            # scratch file, kept only when the trial fails.
            path = {"all": kept / name, "failures": Path(scratch) / name, "none": None}[spec.mcap]
            if path is not None:
                path.parent.mkdir(parents=True, exist_ok=True)
            meta = {"experiment": loaded.experiment.name, "participant": pid,
                    "participant_group": person.group, "trial_index": str(plan.index),
                    # The trial's place in the protocol and its factor levels.
                    **plan.metadata()}
            try:
                # One SUMO per process: a Dask worker given more than one thread must
                # still run one trial at a time.
                with _sumo_lock:
                    result = run_trial(ridden, plan, pid, path)
                if isinstance(result.error, KeyboardInterrupt):
                    raise result.error  # Ctrl-C stops the batch; its file is finished
                summary: Mapping[str, Any] = result.summary
                error = None if result.error is None else _describe(result.error)
            except Exception as exc:  # a failing trial must not stop the batch
                summary, error = {"outcome": "error", "reason": _describe(exc)}, _describe(exc)
            row = {"participant_index": index, **summary_record(meta, summary)}
            row.update({f"param.{key}": value for key, value in person.parameters.items()})
            row["error"] = error
            simulated += float(summary.get("duration") or 0.0)
            row["file"] = None if path is None else _keep(spec, path, kept / name, str(row["outcome"]))
            rows.append(row)
            outcomes[plan.index] = str(row["outcome"])
            left = practice_left(loaded.protocol, plans, outcomes)
    return ParticipantRows(index, pid, rows, loaded.plan_sha256(pid),
                           time.perf_counter() - started, simulated, len(plans) - len(rows))


def _describe(error: BaseException) -> str:
    return f"{type(error).__name__}: {error}"


def _keep(spec: BatchSpec, path: Path, target: Path, outcome: str) -> str | None:
    """Where the trial's file stays, relative to the batch folder (None when dropped)."""
    for candidate in (path, partial_path(path)):
        if not candidate.exists():
            continue
        if spec.mcap == "all" or (spec.mcap == "failures" and outcome in FAILED_OUTCOMES):
            if candidate != target.with_name(candidate.name):
                target.parent.mkdir(parents=True, exist_ok=True)
                shutil.move(candidate, target.with_name(candidate.name))
            return str(target.with_name(candidate.name).relative_to(spec.out))
        candidate.unlink()
    return None
