"""What the participant's view costs the 1 kHz loop, and how late its picture is.

Runs, ``--repeats`` times and alternating, the same real-time trial of
``experiments/demo-realtime.yaml`` (1 kHz loop, SUMO, the SJTU pedal unit and the Stewart
platform on the rig link) against ``bikesim virtual-rig`` on loopback, whose scripted rider
waits ``--seconds`` − 5 s at the kerb and then crosses: once with no view, once with the view
server and a headless Chromium (Debian's, software WebGL through SwiftShader, ``--width`` ×
``--height``) drawing the first-person view. The trial is preceded by one unpaced warm-up,
as ``bikesim run --realtime`` does.

Prints JSON: for the trials without and with the view, the medians over repeats of the
loop's lateness p50, p99 and maximum [µs], its overruns and overrun share; for the view,
the medians of the latency from the loop sending a frame to the browser drawing it (p50,
p99, max [ms], as the page reports it on the loop's clock), the frames drawn per second and
the frames sent, dropped and drawn; and the rise in overrun share, in percentage points.
Last, for what the machine's renderer can do with no loop beside it, the frames per second
the same page draws while ``bikesim view`` replays the last trial viewed, from its file.

    python bench/display.py [--repeats N] [--seconds S] [--width W --height H]
"""

from __future__ import annotations

import argparse
import json
import queue
import statistics
import sys
import tempfile
import threading
from pathlib import Path
from typing import Any

from playwright.sync_api import sync_playwright
from realtime import EXPERIMENT, Rehearsal

from bikesim.display.link import ViewServer
from bikesim.display.replay import replay
from bikesim.hil.connect import RigConnection
from bikesim.hil.pacing import Pacer
from bikesim.hil.virtual_rig import spawn
from bikesim.session.trial import run_trial
from bikesim.session.view import scene_stream

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from tests.display.browser import CHROMIUM_ARGS, chromium_path  # noqa: E402


def _median(values: list[Any]) -> float | None:
    present = [v for v in values if v is not None]
    return round(statistics.median(present), 3) if present else None


COUNT_FRAMES = """seconds => new Promise(done => {
  let frames = 0;
  const start = performance.now();
  const count = () => {
    frames += 1;
    if (performance.now() - start < seconds * 1000) requestAnimationFrame(count);
    else done(frames / ((performance.now() - start) / 1000));
  };
  requestAnimationFrame(count);
})"""


def replayed_fps(browser: Any, trial: Path, width: int, height: int, seconds: float) -> float:
    """Frames per second a page draws over ``seconds`` [s] while ``bikesim view`` replays
    ``trial`` from its file, with no loop running."""
    urls: queue.Queue[str] = queue.Queue()
    player = threading.Thread(target=replay, args=(trial, "127.0.0.1:0", 1.0),
                              kwargs={"ready": urls.put, "waiting": lambda: None}, daemon=True)
    player.start()
    page = browser.new_page(viewport={"width": width, "height": height})
    page.goto(urls.get(timeout=60))
    page.wait_for_function("window.bikesimView.state().drawn_seq !== null", timeout=60_000)
    fps = float(page.evaluate(COUNT_FRAMES, seconds))
    player.join()
    page.close()
    return fps


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--seconds", type=float, default=20.0)
    parser.add_argument("--width", type=int, default=800)
    parser.add_argument("--height", type=int, default=450)
    parser.add_argument("--spin-us", type=float, default=None,
                        help="the pacer's spin before each tick [µs] (its default if not given)")
    args = parser.parse_args()
    results: dict[str, list[dict[str, Any]]] = {"off": [], "on": []}
    last_viewed: Path | None = None
    with tempfile.TemporaryDirectory() as temporary, sync_playwright() as playwright:
        folder = Path(temporary)
        rehearsal = Rehearsal.in_folder(folder, args.seconds)
        loaded, plan = rehearsal.loaded, rehearsal.plan
        experiment = loaded.experiment
        rehearsal.warm_up()
        browser = playwright.chromium.launch(executable_path=str(chromium_path()), headless=True,
                                             args=CHROMIUM_ARGS)
        for repeat in range(args.repeats):
            for mode in (("off", "on") if repeat % 2 == 0 else ("on", "off")):
                with spawn(folder, EXPERIMENT, "--rider", str(rehearsal.script_file)) as rig, \
                        RigConnection(rig.address, rehearsal.link, rehearsal.limits) as connection, \
                        ViewServer("127.0.0.1:0") as server:
                    observers = []
                    page = None
                    if mode == "on":
                        page = browser.new_page(viewport={"width": args.width,
                                                          "height": args.height})
                        page.goto(server.url)
                        page.wait_for_function("window.bikesimView.state().connected")
                        observers.append(scene_stream(loaded, plan, "P01", server))
                    pacer = (Pacer(loaded.clock.dt) if args.spin_us is None
                             else Pacer(loaded.clock.dt, spin=args.spin_us * 1e-6))
                    result = run_trial(loaded, plan, "P01", folder / f"trial-{mode}-{repeat}.mcap",
                                       pacer=pacer, controls=connection.rider, observers=observers)
                    if page is not None:
                        page.close()
                        last_viewed = result.path
                timing = pacer.summary()
                results[mode].append({"timing": timing, "display": result.summary.get("display"),
                                      "outcome": result.summary["outcome"]})
                print(f"{mode}: {result.summary['outcome']}, overruns {timing.overruns} of "
                      f"{timing.ticks}, lateness p99 {timing.lateness_p99 * 1e6:.0f} µs"
                      + ("" if mode == "off" else
                         f", latency p99 {result.summary['display']['latency_p99_ms']} ms, "
                         f"{result.summary['display']['fps']:.1f} fps"), file=sys.stderr)
        assert last_viewed is not None
        fps_replayed = replayed_fps(browser, last_viewed, args.width, args.height,
                                    min(5.0, args.seconds / 2))
        browser.close()

    def loop(mode: str) -> dict[str, Any]:
        timings = [r["timing"] for r in results[mode]]
        return {"lateness_p50_us": _median([t.lateness_p50 * 1e6 for t in timings]),
                "lateness_p99_us": _median([t.lateness_p99 * 1e6 for t in timings]),
                "lateness_max_us": _median([t.lateness_max * 1e6 for t in timings]),
                "overruns": _median([t.overruns for t in timings]),
                "overrun_share_pct": _median([100 * t.overrun_share for t in timings]),
                "ticks": _median([t.ticks for t in timings]),
                "outcomes": [r["outcome"] for r in results[mode]]}

    shown = [r["display"] for r in results["on"]]
    off, on = loop("off"), loop("on")
    print(json.dumps({
        "experiment": experiment.name, "repeats": args.repeats, "loop_hz": round(1 / loaded.clock.dt),
        "viewport": [args.width, args.height], "browser": "Chromium, SwiftShader (software WebGL)",
        "view_off": off, "view_on": on,
        "overrun_rise_pp": (None if on["overrun_share_pct"] is None or off["overrun_share_pct"] is None
                            else round(on["overrun_share_pct"] - off["overrun_share_pct"], 4)),
        "view": {key: _median([d[key] for d in shown]) for key in (
            "latency_p50_ms", "latency_p99_ms", "latency_max_ms", "fps", "rate_hz",
            "frames_sent", "frames_dropped", "frames_drawn", "frames_skipped_by_server")},
        "fps_replayed_without_loop": round(fps_replayed, 1),
    }, indent=2))


if __name__ == "__main__":
    main()
