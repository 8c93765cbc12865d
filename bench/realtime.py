"""How well a real-time trial on the rig link keeps time, against this machine's floor.

Runs, ``--repeats`` times: a real-time trial of ``experiments/demo-realtime.yaml`` (1 kHz
loop, SUMO, the SJTU pedal unit's resistance and the Stewart platform on the link)
against ``bikesim virtual-rig`` on loopback at the experiment's 500 Hz, whose scripted
rider waits ``--seconds`` − 5 s at the kerb and then crosses, so that the trial lasts
about ``--seconds``; then, in the same invocation, an empty loop paced the same way for as
many ticks (the floor: what the OS gives a loop that does nothing). The trial is preceded
by one unpaced warm-up, as ``bikesim run --realtime`` does.

Prints JSON: for the trial and the floor the median over repeats of the tick lateness
p50, p99 and maximum [µs] and the overruns; the ratio of the trial's p99 to the floor's;
the sensor-to-command round trip as the rig measured it (p50, p99, max [µs]); and the
link's counts.

    python bench/realtime.py [--repeats N] [--seconds S]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import statistics
import tempfile
from pathlib import Path
from typing import Any

from bikesim.hil.component import ScriptedRider
from bikesim.hil.connect import RigConnection
from bikesim.hil.pacing import Pacer, TimingSummary, paced_floor
from bikesim.hil.protocol import DeviceLimits
from bikesim.hil.script import load_script
from bikesim.hil.virtual_rig import spawn
from bikesim.protocol.load import LoadedExperiment, load_experiment
from bikesim.protocol.planning import TrialPlan
from bikesim.rig.settings import LinkSettings
from bikesim.session.trial import run_trial

ROOT = Path(__file__).resolve().parents[1]
EXPERIMENT = ROOT / "experiments" / "demo-realtime.yaml"


def _micro(summaries: list[TimingSummary]) -> dict[str, float]:
    return {
        "lateness_p50_us": round(statistics.median(s.lateness_p50 for s in summaries) * 1e6, 1),
        "lateness_p99_us": round(statistics.median(s.lateness_p99 for s in summaries) * 1e6, 1),
        "lateness_max_us": round(statistics.median(s.lateness_max for s in summaries) * 1e6, 1),
        "overruns": statistics.median(s.overruns for s in summaries),
        "overrun_share": statistics.median(s.overrun_share for s in summaries),
        "ticks": statistics.median(s.ticks for s in summaries),
    }


@dataclasses.dataclass(frozen=True)
class Rehearsal:
    """The demo's real-time trial lasting about ``seconds``, its rig's limits, and the
    virtual rig's rider script in a folder: it waits ``seconds`` − 5 s, then crosses."""

    loaded: LoadedExperiment
    plan: TrialPlan
    limits: DeviceLimits
    script_file: Path

    @classmethod
    def in_folder(cls, folder: Path, seconds: float) -> Rehearsal:
        loaded = load_experiment(EXPERIMENT)
        experiment = loaded.experiment
        assert experiment.rig is not None and experiment.platform is not None
        plan = dataclasses.replace(loaded.trials[0], timeout=seconds + 30.0)
        limits = DeviceLimits.from_rig(experiment.rig, experiment.platform.to_config())
        script_file = folder / "rider.csv"
        go = seconds - 5.0  # the crossing takes about 4 s
        script_file.write_text("time,pedal_torque,front_brake,rear_brake,handlebar_angle\n"
                               f"0,0,0,0,0\n{go},0,0,0,0\n{go + 0.001},30,0,0,0\n")
        return cls(loaded, plan, limits, script_file)

    @property
    def link(self) -> LinkSettings:
        rig = self.loaded.experiment.rig
        assert rig is not None
        return rig.link

    def warm_up(self) -> None:
        """One unpaced run with the script as the rider, as ``bikesim run --realtime`` does."""
        script = load_script(self.script_file)
        run_trial(self.loaded, self.plan, "P01", None, controls=lambda wiring, dt: ScriptedRider(
            script, self.link, dt, wiring))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=1)
    parser.add_argument("--seconds", type=float, default=60.0)
    args = parser.parse_args()
    trials: list[TimingSummary] = []
    floors: list[TimingSummary] = []
    round_trips: list[dict[str, Any]] = []
    links: list[dict[str, Any]] = []
    with tempfile.TemporaryDirectory() as temporary:
        folder = Path(temporary)
        rehearsal = Rehearsal.in_folder(folder, args.seconds)
        loaded, experiment = rehearsal.loaded, rehearsal.loaded.experiment
        rehearsal.warm_up()
        for repeat in range(args.repeats):
            with spawn(folder, EXPERIMENT, "--rider", str(rehearsal.script_file)) as rig, \
                    RigConnection(rig.address, rehearsal.link, rehearsal.limits) as connection:
                pacer = Pacer(loaded.clock.dt)
                result = run_trial(loaded, rehearsal.plan, "P01", folder / f"trial-{repeat}.mcap",
                                   pacer=pacer, controls=connection.rider)
            trials.append(pacer.summary())
            links.append({**result.summary["rig_link"], "outcome": result.summary["outcome"],
                          "duration_s": result.summary["duration"]})
            round_trips.append(rig.stats)
            floors.append(paced_floor(loaded.clock.dt, trials[-1].ticks))
    trial, floor = _micro(trials), _micro(floors)

    def median(name: str) -> float:
        return round(statistics.median(r[name] for r in round_trips), 1)

    print(json.dumps({
        "experiment": experiment.name, "repeats": args.repeats, "loop_hz": round(1 / loaded.clock.dt),
        "link_hz": rehearsal.link.rate_hz,
        "trial": trial, "floor": floor,
        "p99_vs_floor": round(trial["lateness_p99_us"] / max(floor["lateness_p99_us"], 1e-3), 3),
        "round_trip": {"p50_us": median("round_trip_p50_us"), "p99_us": median("round_trip_p99_us"),
                       "max_us": median("round_trip_max_us"),
                       "samples": statistics.median(r["round_trips"] for r in round_trips)},
        "link": links[-1],
    }, indent=2))


if __name__ == "__main__":
    main()
