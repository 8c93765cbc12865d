"""Where the time of a co-simulated trial goes, in microseconds per SUMO step.

Runs an experiment's first trial once to warm up (kernels compiled, files cached), then
``--repeats`` times under cProfile, and sums each function's own time (cProfile's
``tottime``) by where the function lives: each bikesim subsystem (``bikesim/traffic``,
``bikesim/record``, ...), SUMO's own step and its other libsumo calls, the MCAP and Foxglove
writers, and the rest. Each sum is divided by the SUMO steps the trials took, the run-out
after each trial included. Between the profiled trials the same trial runs unprofiled.

cProfile adds a fixed cost to every Python call it sees, so profiled times are larger than
unprofiled ones and weigh code with many small calls the most. The JSON gives each part's
profiled microseconds per SUMO step (``profiled_us_per_sumo_step``), its share of the
profiled total, and that share of the unprofiled trials' median time per SUMO step
(``us_per_sumo_step``, an estimate: where the time goes, scaled to how long it takes).

    python bench/step_profile.py [--experiment FILE] [--repeats N]
"""

from __future__ import annotations

import argparse
import cProfile
import json
import pstats
import statistics
import tempfile
from collections import defaultdict
from pathlib import Path

from cosim_overhead import ROOT, full_trial

from bikesim.protocol.load import load_experiment

SUMO_STEP = "<built-in method libsumo._libsumo.simulation_step>"


def part_of(filename: str, function: str) -> str:
    """The part of the program a profiled function belongs to."""
    if function == SUMO_STEP:
        return "sumo_step"
    if "libsumo" in filename or "traci" in filename or "libsumo" in function:
        return "sumo_other_calls"
    if "/bikesim/" in filename:
        folder = filename.split("/bikesim/", 1)[1].split("/", 1)[0]
        return f"bikesim.{folder.removesuffix('.py')}"
    if "foxglove" in filename or "foxglove" in function or "mcap" in filename:
        return "mcap_and_foxglove"
    if "numba" in filename or "CPUDispatcher" in function:
        return "numba_dispatch"
    return "other"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--experiment", type=Path, default=ROOT / "experiments" / "demo.yaml")
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    loaded = load_experiment(args.experiment)
    profile = cProfile.Profile()
    steps = 0
    unprofiled: list[float] = []  # s per SUMO step
    with tempfile.TemporaryDirectory() as folder:
        full_trial(loaded, Path(folder) / "warmup.mcap")
        for repeat in range(args.repeats):
            profile.enable()
            full_trial(loaded, Path(folder) / f"trial-{repeat}.mcap")
            profile.disable()
            wall, trial_steps, _duration = full_trial(loaded, Path(folder) / f"plain-{repeat}.mcap")
            unprofiled.append(wall / trial_steps)
    stats = pstats.Stats(profile)
    per_part: dict[str, float] = defaultdict(float)
    for (filename, _line, function), row in stats.stats.items():  # type: ignore[attr-defined]
        calls, _primitive, own_time, _cumulative, _callers = row
        if function == SUMO_STEP:
            steps += calls
        per_part[part_of(filename, function)] += own_time
    parts = sorted(per_part.items(), key=lambda item: -item[1])
    profiled_total = sum(per_part.values())
    unprofiled_us = statistics.median(unprofiled) * 1e6
    print(json.dumps({
        "experiment": args.experiment.name,
        "sumo_steps": steps // args.repeats,
        "us_per_sumo_step": {part: round(unprofiled_us * seconds / profiled_total, 2)
                             for part, seconds in parts},
        "us_per_sumo_step_total": round(unprofiled_us, 2),
        "share": {part: round(seconds / profiled_total, 4) for part, seconds in parts},
        "profiled_us_per_sumo_step": {part: round(seconds * 1e6 / steps, 2)
                                      for part, seconds in parts},
    }, indent=2))


if __name__ == "__main__":
    main()
