"""Throughput of batch studies: 2 workers against 1, in local and Dask modes.

Runs the same slice of the critical-gap recovery study (``--participants`` synthetic
participants, 10 trials each, no trial files kept; by default 100, 1000 trials, a small
study) with 1 and with 2 local worker
processes, and on a Dask cluster of 1 and of 2 ``dask worker --nthreads 1`` processes
started on 127.0.0.1, alternating the configurations ``--repeats`` times so that machine
noise hits all alike. Each run is a whole ``run_batch``: worker start-up, the
experiment's load in every worker and writing the results count against it, as they
do for a user. Prints JSON: per configuration the median wall time [s], trials per
second and the real-time factor (simulated seconds per wall second), and the ratios
``local_2_vs_1`` and ``dask_2_vs_1`` of throughput with 2 workers to 1.

    python bench/batch_scaling.py [--participants N] [--repeats N] [--experiment FILE]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

if TYPE_CHECKING:
    from bikesim.study.participant import BatchSpec


def timed(spec: BatchSpec, *, workers: int = 1, scheduler: str | None = None) -> tuple[float, int, float]:
    """(wall seconds, trials, simulated seconds) of one whole batch."""
    from bikesim.study.batch import run_batch

    report = run_batch(spec, workers=workers, scheduler=scheduler)
    return report.wall_time, report.trials, report.simulated_time


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--participants", type=int, default=100)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--experiment", type=Path,
                        default=ROOT / "experiments" / "critical-gap-recovery.yaml")
    args = parser.parse_args()
    # Imported here, not at the top: every local worker process imports this script as its
    # main module, as a user's workers import the `bikesim` command's (which imports no
    # study module at the top), and the test module and the batch driver would cost each
    # of them about 1.8 s of imports (pytest, pandas, pyarrow) that no user's worker pays.
    from bikesim.study.participant import BatchSpec
    from tests.study.test_batch import dask_cluster

    experiment = args.experiment.resolve()
    walls: dict[str, list[float]] = {"local_1": [], "local_2": [], "dask_1": [], "dask_2": []}
    trials = 0
    simulated = 0.0
    with tempfile.TemporaryDirectory() as folder:
        for repeat in range(args.repeats):
            for name in walls:
                spec = BatchSpec(experiment, args.participants, "none",
                                 Path(folder) / f"{name}-{repeat}")
                workers = int(name[-1])
                if name.startswith("local"):
                    wall, trials, simulated = timed(spec, workers=workers)
                else:
                    # A cluster is up before a user's batch starts, and gone afterwards so
                    # that its idle processes do not share the machine with the next run.
                    with dask_cluster(workers=workers) as address:
                        wall, trials, simulated = timed(spec, scheduler=address)
                walls[name].append(wall)
    medians = {name: statistics.median(values) for name, values in walls.items()}
    print(json.dumps({
        "participants": args.participants, "trials_per_batch": trials,
        "simulated_seconds_per_batch": round(simulated, 1), "repeats": args.repeats,
        **{name: {"median_wall_s": round(median, 2), "trials_per_s": round(trials / median, 2),
                  "real_time_factor": round(simulated / median, 1)}
           for name, median in medians.items()},
        "local_2_vs_1": round(medians["local_1"] / medians["local_2"], 3),
        "dask_2_vs_1": round(medians["dask_1"] / medians["dask_2"], 3),
    }, indent=2))


if __name__ == "__main__":
    main()
