"""How well a real-time trial keeps time, against this machine's floor.

Runs, alternating ``--repeats`` times: the demo's first trial paced tick by tick to the
wall clock (``run_trial(..., pacer=Pacer(dt))``, the synthetic rider in process, 1 kHz,
after one unpaced warm-up trial as ``bikesim run --realtime`` runs),
and an empty loop paced the same way for as many ticks (the floor: what the OS gives a
loop that does nothing). Prints JSON: per run kind the median over repeats of the tick
lateness p50, p99 and maximum [µs] and the overrun share, and the ratio of the trial's
p99 to the floor's.

    python bench/realtime.py [--repeats N] [--experiment FILE]
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
from pathlib import Path

from bikesim.hil.pacing import Pacer, TimingSummary, paced_floor, warm_up
from bikesim.protocol.load import load_experiment
from bikesim.sim.trial import run_trial

ROOT = Path(__file__).resolve().parents[1]


def _micro(summaries: list[TimingSummary]) -> dict[str, float]:
    return {
        "lateness_p50_us": round(statistics.median(s.lateness_p50 for s in summaries) * 1e6, 1),
        "lateness_p99_us": round(statistics.median(s.lateness_p99 for s in summaries) * 1e6, 1),
        "lateness_max_us": round(statistics.median(s.lateness_max for s in summaries) * 1e6, 1),
        "overrun_share": statistics.median(s.overrun_share for s in summaries),
        "ticks": statistics.median(s.ticks for s in summaries),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--experiment", type=Path, default=ROOT / "experiments" / "demo.yaml")
    args = parser.parse_args()
    loaded = load_experiment(args.experiment)
    plan = loaded.trials[0]
    trials: list[TimingSummary] = []
    floors: list[TimingSummary] = []
    warm_up(loaded, plan, loaded.experiment.participants[0])  # as bikesim run --realtime does
    with tempfile.TemporaryDirectory() as folder:
        for repeat in range(args.repeats):
            pacer = Pacer(loaded.clock.dt)
            run_trial(loaded, plan, loaded.experiment.participants[0],
                      Path(folder) / f"trial-{repeat}.mcap", pacer=pacer)
            trials.append(pacer.summary())
            floors.append(paced_floor(loaded.clock.dt, trials[-1].ticks))
    trial, floor = _micro(trials), _micro(floors)
    print(json.dumps({
        "experiment": loaded.experiment.name, "repeats": args.repeats,
        "trial": trial, "floor": floor,
        "p99_vs_floor": round(trial["lateness_p99_us"] / max(floor["lateness_p99_us"], 1e-3), 3),
    }, indent=2))


if __name__ == "__main__":
    main()
