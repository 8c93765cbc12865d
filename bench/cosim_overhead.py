"""Cost of a full co-simulated trial against bare libsumo stepping of the same traffic.

Runs the demo's first trial with everything on (rider, bicycle dynamics at
1 kHz, gap-controlled traffic, event detection, MCAP logging at 100 Hz), and,
in the same process and run, bare libsumo stepping of the same network with
the same vehicles for the same number of SUMO steps. The two alternate so that
machine noise hits both alike; medians are reported. Two more runs alternate
with them: the traffic component alone (gap-controlled traffic reading, deriving
and detecting, no bicycle) for the same SUMO steps, ``traffic_only_vs_bare_sumo``;
bare stepping that also receives every vehicle's lane position every step
(``bare_sumo_reading_positions_vs_bare_sumo``: what reading every vehicle would cost,
which the traffic does only for yielding vehicles, reading non-yielding ones near
their conflict points); and the full trial without the rider's bicycle in SUMO
(``traffic.ego: off``), ``overhead_vs_bare_sumo_ego_off``. Prints JSON.

Bare stepping is libsumo's public ``libsumo.simulationStep()``, as a script of its own
would call it (and as the figures before bikesim stepped through libsumo's compiled call
were measured). ``*_vs_bare_compiled_step`` are the same times against bare stepping
through that compiled call (``SumoSimulation.step``), which skips the public wrapper's
step-listener bookkeeping: the floor of what any caller can reach.

    python bench/cosim_overhead.py [--repeats N] [--experiment FILE]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import statistics
import tempfile
import time
from pathlib import Path

import libsumo
import numpy as np

from bikesim.protocol.load import LoadedExperiment, load_experiment
from bikesim.session.trial import planned_vehicles, run_trial
from bikesim.sim.clock import Clock, seconds_to_ns
from bikesim.sim.component import TrialContext
from bikesim.sim.events import EventLog, EventQueue
from bikesim.sim.master import Master
from bikesim.sim.phases import PhaseMachine
from bikesim.sim.signals import SignalBus
from bikesim.traffic.component import GapControlledTraffic, load_stream
from bikesim.traffic.sumo import SumoSimulation

ROOT = Path(__file__).resolve().parents[1]


def full_trial(loaded: LoadedExperiment, out: Path) -> tuple[float, int, float]:
    """(wall seconds, SUMO steps, simulated seconds) of one complete trial."""
    plan = loaded.trials[0]
    started = time.perf_counter()
    result = run_trial(loaded, plan, loaded.experiment.participants[0], out)
    wall = time.perf_counter() - started
    if result.error is not None:
        raise RuntimeError(f"benchmark trial failed: {result.error}")
    return wall, result.sumo_steps, result.summary["duration"]


def bare_sumo(loaded: LoadedExperiment, steps: int, *, compiled_step: bool = False) -> float:
    """Wall seconds to start SUMO, queue the same vehicles and step ``steps`` times, with
    ``libsumo.simulationStep()`` (or, ``compiled_step``, the adapter's compiled call)."""
    plan = loaded.trials[0]
    step_ns = seconds_to_ns(loaded.experiment.traffic.step_length)
    started = time.perf_counter()
    with SumoSimulation(loaded.scenario.net_file, step_ns, seed=0) as simulation:
        load_stream(simulation, loaded.scenario.crossings, planned_vehicles(loaded, plan))
        step = simulation.step if compiled_step else libsumo.simulationStep
        for _ in range(steps):
            step()
    return time.perf_counter() - started


def bare_sumo_reading(loaded: LoadedExperiment, steps: int) -> float:
    """As :func:`bare_sumo`, but also receiving every vehicle's lane position each step
    through the subscriptions the traffic component uses for yielding vehicles."""
    plan = loaded.trials[0]
    step_ns = seconds_to_ns(loaded.experiment.traffic.step_length)
    vehicles = planned_vehicles(loaded, plan)
    departures: dict[int, list[str]] = {}
    for vehicle in vehicles:
        departures.setdefault(vehicle.depart_step, []).append(vehicle.vehicle_id)
    started = time.perf_counter()
    with SumoSimulation(loaded.scenario.net_file, step_ns, seed=0) as simulation:
        load_stream(simulation, loaded.scenario.crossings, vehicles)
        for step in range(steps):
            simulation.step()
            for vehicle_id in departures.pop(step, ()):
                simulation.subscribe(vehicle_id)
            simulation.subscription_results()
    return time.perf_counter() - started


def traffic_only(loaded: LoadedExperiment, steps: int) -> float:
    """Wall seconds to run the traffic component alone for ``steps`` SUMO steps, in a
    master whose base step is the SUMO step (so no idle bicycle ticks are counted)."""
    plan = loaded.trials[0]
    step_ns = seconds_to_ns(loaded.experiment.traffic.step_length)
    events = EventLog()
    ctx = TrialContext(Clock(step_ns), SignalBus(), EventQueue(), events,
                       PhaseMachine(events, len(loaded.scenario.crossings)),
                       np.random.default_rng(0))
    started = time.perf_counter()
    with SumoSimulation(loaded.scenario.net_file, step_ns, seed=0) as simulation:
        traffic = GapControlledTraffic(simulation, loaded.scenario.crossings,
                                       planned_vehicles(loaded, plan))
        Master(ctx, [traffic]).run(max_ticks=steps - 1)  # start() takes the first step
    return time.perf_counter() - started


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=9)
    parser.add_argument("--experiment", type=Path, default=ROOT / "experiments" / "demo.yaml")
    args = parser.parse_args()
    loaded = load_experiment(args.experiment)
    no_ego = dataclasses.replace(loaded, experiment=loaded.experiment.model_copy(update={
        "traffic": loaded.experiment.traffic.model_copy(update={"ego": "off"})}))
    full: list[float] = []
    bare: list[float] = []
    bare_compiled: list[float] = []
    traffic: list[float] = []
    reading: list[float] = []
    full_no_ego: list[float] = []
    with tempfile.TemporaryDirectory() as folder:
        full_trial(loaded, Path(folder) / "warmup.mcap")
        for repeat in range(args.repeats):
            wall, steps, duration = full_trial(loaded, Path(folder) / f"trial-{repeat}.mcap")
            full.append(wall)
            bare.append(bare_sumo(loaded, steps))
            bare_compiled.append(bare_sumo(loaded, steps, compiled_step=True))
            traffic.append(traffic_only(loaded, steps))
            reading.append(bare_sumo_reading(loaded, steps))
            full_no_ego.append(full_trial(no_ego, Path(folder) / f"no-ego-{repeat}.mcap")[0])
    ratios = [f / b for f, b in zip(full, bare, strict=True)]

    def median_ratio(times: list[float], baseline: list[float] = bare) -> float:
        return round(statistics.median(t / b for t, b in zip(times, baseline, strict=True)), 3)

    print(json.dumps({
        "overhead_vs_bare_sumo": round(statistics.median(ratios), 3),
        "overhead_vs_bare_sumo_ego_off": median_ratio(full_no_ego),
        "traffic_only_vs_bare_sumo": median_ratio(traffic),
        "bare_sumo_reading_positions_vs_bare_sumo": median_ratio(reading),
        "overhead_vs_bare_compiled_step": median_ratio(full, bare_compiled),
        "traffic_only_vs_bare_compiled_step": median_ratio(traffic, bare_compiled),
        "realtime_factor": round(duration / statistics.median(full), 1),
        "full_trial_s_median": round(statistics.median(full), 4),
        "bare_sumo_s_median": round(statistics.median(bare), 4),
        "bare_compiled_step_s_median": round(statistics.median(bare_compiled), 4),
        "simulated_s": duration,
        "sumo_steps": steps,
        "master_ticks_per_s": round(duration / loaded.clock.dt / statistics.median(full)),
        "repeats": args.repeats,
        "ratio_min_max": [round(min(ratios), 3), round(max(ratios), 3)],
    }, indent=2))


if __name__ == "__main__":
    main()
