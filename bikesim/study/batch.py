"""Batch studies: every trial of many synthetic participants, on local processes or Dask.

One task is one participant (:mod:`bikesim.study.participant`, what a worker runs):
a worker process loads the experiment once, draws the
participant from the population (:mod:`bikesim.riders.population`) and runs its trials
one after another through the full lockstep simulation (:func:`bikesim.session.trial.run_trial`).
libsumo allows one simulation per process and is not thread-safe, so every worker is a
process of its own with one thread: a local pool of processes, or Dask distributed
workers started with ``--nthreads 1``.

Output, in the batch folder:

- ``participants/<id>.parquet``: a participant's rows, written atomically when it
  finishes; a batch run again skips the participants that have one (resume);
- ``results.parquet``: every participant's rows in participant order, one row per trial;
- ``trials/<id>/trial-NNN.mcap``: the trial files kept (``--mcap all``, or only the
  failed trials' with ``failures``);
- ``batch.json``: what the batch is (experiment, seed, participants).

A participant's rows depend on the experiment, the seed and its index only, so every
mode and worker count gives the same ``results.parquet``.
"""

from __future__ import annotations

import contextlib
import os
import signal
import time
from collections.abc import Callable, Generator, Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass
from itertools import islice
from multiprocessing import get_context
from pathlib import Path
from typing import Any

import orjson
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

import bikesim
from bikesim.errors import BikesimError, InputError
from bikesim.foundation.outputs import check_output_folder
from bikesim.protocol.load import LoadedExperiment
from bikesim.record.session import fsync_folder
from bikesim.review.export import read_parquet
from bikesim.riders.population import participant_ids
from bikesim.session.runner import Terminated, stop_trials_once
from bikesim.study.participant import (
    BatchSpec,
    ParticipantRows,
    loaded_experiment,
    run_participant,
    run_participant_locally,
)

PARTICIPANTS_FOLDER = "participants"
RESULTS_FILE = "results.parquet"


@dataclass(frozen=True)
class BatchReport:
    """What a batch did: participants run now and earlier, trials, time [s]."""

    out: Path
    results: Path
    run: int
    skipped: int
    trials: int
    outcomes: dict[str, int]
    wall_time: float
    trial_wall_time: float
    simulated_time: float
    unrun: int = 0
    """Planned practice trials left unrun, their blocks' criteria met."""


ProgressCallback = Callable[[int], None]
"""Called with the number of planned trials just done with: run, or left unrun by a met
practice criterion."""


def _participant_file(out: Path, participant: str) -> Path:
    return out / PARTICIPANTS_FOLDER / f"{participant}.parquet"


def _write_atomically(frame: pd.DataFrame, path: Path,
                      metadata: Mapping[str, str] | None = None) -> None:
    """Write ``frame`` as Parquet to ``path`` through a temporary file and a rename, so that
    a batch killed at any moment leaves either no file or a whole one."""
    path.parent.mkdir(parents=True, exist_ok=True)
    temporary = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    table = pa.Table.from_pandas(frame, preserve_index=False)
    table = table.replace_schema_metadata({**(table.schema.metadata or {}),
                                           b"bikesim": orjson.dumps(dict(metadata or {}))})
    with open(temporary, "wb") as stream:
        pq.write_table(table, stream)
        stream.flush()
        os.fsync(stream.fileno())
    os.replace(temporary, path)
    fsync_folder(path.parent)


def _finished_plan_sha(path: Path) -> str | None:
    """The plan hash a participant's finished file was run with (None when unreadable)."""
    try:
        metadata = pq.read_schema(path).metadata or {}
        return str(orjson.loads(metadata[b"bikesim"])["plan_sha256"])
    except (OSError, KeyError, ValueError):
        return None


def prepare(spec: BatchSpec, loaded: LoadedExperiment) -> tuple[list[int], list[int]]:
    """(participants to run, participants finished earlier), by index; refuses a batch
    folder that holds another study's participants."""
    to_run, done = [], []
    for index, pid in enumerate(participant_ids(spec.participants)):
        path = _participant_file(spec.out, pid)
        if not path.exists():
            to_run.append(index)
            continue
        if _finished_plan_sha(path) != loaded.plan_sha256(pid):
            raise InputError(f"holds participant {pid} of a different study (another experiment, "
                             "seed or population); give the batch another --out", file=spec.out)
        done.append(index)
    return to_run, done


@dataclass(frozen=True)
class BatchPlan:
    """What a batch is about to do, decided before anything is written: the participants
    to run and those finished earlier (by index), and the Dask client (None: local mode)."""

    to_run: list[int]
    done: list[int]
    client: Any = None


def plan_batch(spec: BatchSpec, loaded: LoadedExperiment, scheduler: str | None = None) -> BatchPlan:
    """The batch's :class:`BatchPlan`: a folder of another study, or a scheduler that does
    not answer, is refused here, before any work."""
    check_output_folder(spec.out, "--out")
    to_run, done = prepare(spec, loaded)
    return BatchPlan(to_run, done, None if scheduler is None else connect(scheduler))


def run_batch(spec: BatchSpec, *, workers: int = 1, scheduler: str | None = None,
              loaded: LoadedExperiment | None = None, plan: BatchPlan | None = None,
              progress: ProgressCallback | None = None) -> BatchReport:
    """Run the batch's unfinished participants and write ``results.parquet``.

    Local mode (no ``scheduler``) runs ``workers`` processes; distributed mode sends one
    task per participant to the Dask scheduler at ``scheduler`` (``tcp://HOST:PORT``).
    ``plan``: the batch as :func:`plan_batch` decided it (which ``scheduler`` then
    need not repeat); the batch closes its client."""
    started = time.perf_counter()
    loaded = loaded if loaded is not None else loaded_experiment(spec)
    plan = plan if plan is not None else plan_batch(spec, loaded, scheduler)
    try:
        return _run_planned(spec, loaded, plan, workers, progress, started)
    finally:
        if plan.client is not None:
            plan.client.close()


def _run_planned(spec: BatchSpec, loaded: LoadedExperiment, plan: BatchPlan, workers: int,
                 progress: ProgressCallback | None, started: float) -> BatchReport:
    to_run, done = plan.to_run, plan.done
    spec.out.mkdir(parents=True, exist_ok=True)
    (spec.out / "batch.json").write_bytes(orjson.dumps({
        "experiment": str(spec.experiment), "name": loaded.experiment.name,
        "seed": loaded.experiment.seed, "participants": spec.participants,
        "bikesim_version": bikesim.__version__}, option=orjson.OPT_INDENT_2))
    outcomes: dict[str, int] = {}
    trials = unrun = 0
    trial_wall = simulated = 0.0
    results = _run_local(spec, to_run, workers) if plan.client is None else \
        _run_distributed(spec, to_run, plan.client)
    # Closed as soon as the loop stops early (Ctrl-C or SIGTERM while a participant's rows are
    # written), so that the workers are stopped then, not whenever the generator is collected.
    with contextlib.closing(results):
        for finished in results:
            frame = pd.DataFrame.from_records(finished.rows)
            _write_atomically(frame, _participant_file(spec.out, finished.participant),
                              {"plan_sha256": finished.plan_sha256})
            for row in finished.rows:
                outcomes[str(row["outcome"])] = outcomes.get(str(row["outcome"]), 0) + 1
            trials += len(finished.rows)
            unrun += finished.unrun
            trial_wall += finished.wall_time
            simulated += finished.simulated_time
            if progress is not None:
                progress(len(finished.rows) + finished.unrun)
    frames = [read_parquet(_participant_file(spec.out, pid))
              for pid in participant_ids(spec.participants)]
    combined = pd.concat(frames, ignore_index=True)
    results_path = spec.out / RESULTS_FILE
    _write_atomically(combined, results_path, {"experiment": loaded.experiment.name,
                                               "participants": str(spec.participants)})
    return BatchReport(spec.out, results_path, len(to_run), len(done), trials, outcomes,
                       time.perf_counter() - started, trial_wall, simulated, unrun)


def _run_local(spec: BatchSpec, indices: Sequence[int], workers: int
               ) -> Generator[ParticipantRows, None, None]:
    """Each participant on a pool of ``workers`` processes, yielded as they finish."""
    if not indices:
        return
    waiting = iter(indices)
    # spawn: a fresh interpreter per worker, never a fork of a process that holds libsumo.
    with ProcessPoolExecutor(max_workers=workers, mp_context=get_context("spawn"),
                             initializer=stop_trials_once) as pool:
        try:
            # One participant per worker at a time, the next given as one finishes: the pool
            # queues more than it runs, and a worker stopped mid-participant would run the
            # queued ones in full before the batch could end.
            running: set[Future[ParticipantRows]] = {
                pool.submit(run_participant_locally, spec, i) for i in islice(waiting, workers)}
            while running:
                done, running = wait(running, return_when=FIRST_COMPLETED)
                running |= {pool.submit(run_participant_locally, spec, i) for i in islice(waiting, len(done))}
                for future in done:
                    yield future.result()
        except BaseException as exc:
            # Ctrl-C, SIGTERM or a failure: do not wait for the participants still running.
            _stop_workers(pool, exc)
            raise


def _stop_workers(pool: ProcessPoolExecutor, cause: BaseException) -> None:
    """Start nothing more on ``pool`` and stop its running participants as Ctrl-C stops a
    trial: each worker finishes its trial's file (aborted) and ends (:func:`stop_trials_once`)."""
    processes = list(pool._processes.values())  # no public way to reach them before Python 3.14
    pool.shutdown(wait=False, cancel_futures=True)
    # A terminal's Ctrl-C reaches the workers (they are in its process group); a SIGTERM sent
    # to this process alone does not. What stopped this process is passed on (SIGINT, SIGTERM
    # or SIGHUP; a failure as SIGTERM), so that the workers' aborted trials give its reason; a
    # worker the first signal reached ignores the second.
    sent = (signal.SIGINT if type(cause) is KeyboardInterrupt
            else cause.signum if isinstance(cause, Terminated) else signal.SIGTERM)
    for process in processes:
        if process.exitcode is None and process.pid is not None:
            with contextlib.suppress(ProcessLookupError):
                os.kill(process.pid, sent)


DASK_CONNECT_TIMEOUT = 5.0
"""s; how long to wait for a Dask scheduler to answer, and for its first worker."""


def _run_distributed(spec: BatchSpec, indices: Sequence[int], client: Any
                     ) -> Generator[ParticipantRows, None, None]:
    """Each participant as one task on the Dask cluster of ``client``."""
    if not indices:
        return
    import distributed

    # distributed is untyped: its calls go through Any.
    dask_completed: Any = distributed.as_completed
    futures = [client.submit(run_participant, spec, i, pure=False,
                             key=f"bikesim-participant-{i}") for i in indices]
    try:
        for future in dask_completed(futures):
            yield future.result()
    except BaseException:
        client.cancel(futures)
        raise


def connect(address: str) -> Any:  # a distributed.Client
    """A ``distributed.Client`` of the scheduler at ``address`` whose workers each run one
    thread; a clear error within :data:`DASK_CONNECT_TIMEOUT` when none answers."""
    if not address.startswith(("tcp://", "tls://", "inproc://", "ucx://")):
        raise InputError("must be a Dask scheduler address such as tcp://HOST:PORT",
                         field="--scheduler", value=address, has_value=True)
    port = address.rpartition(":")[2]
    if port.isdigit() and int(port) > 65_535:  # refused at once, not after the connect timeout
        raise InputError(f"port {port} is out of range 0 to 65535", field="--scheduler",
                         value=address, has_value=True)
    import distributed

    Client: Any = distributed.Client  # untyped library: calls go through Any
    try:
        client = Client(address, timeout=f"{DASK_CONNECT_TIMEOUT:g}s")
    except (OSError, TimeoutError) as exc:
        raise InputError(f"no Dask scheduler answers there within {DASK_CONNECT_TIMEOUT:g} s "
                         f"({type(exc).__name__}); start one with `dask scheduler` and workers with "
                         "`dask worker ADDRESS --nthreads 1`", field="--scheduler", value=address,
                         has_value=True) from None
    try:
        client.wait_for_workers(1, timeout=DASK_CONNECT_TIMEOUT)
    except TimeoutError:
        client.close()
        raise InputError(f"the Dask scheduler has no workers after {DASK_CONNECT_TIMEOUT:g} s; "
                         "start them with `dask worker ADDRESS --nthreads 1`", field="--scheduler",
                         value=address, has_value=True) from None
    threads = {worker: info.get("nthreads") for worker, info in
               client.scheduler_info()["workers"].items()}
    crowded = [worker for worker, count in threads.items() if count != 1]
    if crowded:
        client.close()
        raise BikesimError(f"Dask workers {', '.join(crowded)} run more than one thread; libsumo "
                           "allows one simulation per process: start them with --nthreads 1")
    client.register_plugin(_without_stack_sampling(), name="bikesim-without-stack-sampling")
    return client


def _without_stack_sampling() -> Any:  # a distributed.WorkerPlugin
    """A plugin that stops a worker's statistical profiler, on every worker of the cluster and
    any that joins later.

    The profiler (the dashboard's Profile page) takes the GIL every 10 ms to walk the stack
    of the thread running a task: a trial's deep Python stack beside it made a one-worker
    batch of the critical-gap recovery study about 12 % slower than with it off. A batch's
    workers run nothing else, so nobody loses a profile they wanted."""
    from distributed.diagnostics.plugin import WorkerPlugin

    class WithoutStackSampling(WorkerPlugin):
        def setup(self, worker: Any) -> None:
            for name in ("profile", "profile-cycle"):
                callback = worker.periodic_callbacks.get(name)
                if callback is not None:
                    callback.stop()

    return WithoutStackSampling()
