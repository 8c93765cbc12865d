"""Write the documentation's pictures of the participant's view of the demo.

Usage: .venv/bin/python scripts/docs_screenshots.py [--out DIR]      (default docs/img)

It runs ``bikesim run experiments/demo.yaml --pace 0.25 --view 127.0.0.1:0`` into a temporary
folder, opens the view in headless Chromium (the flags the browser tests use) and holds it,
with ``bikesimView.pauseAt``, on the first frame at or after :data:`HOLD_T` of the second
trial, when a car crosses in front: view-single.png (1280 × 720), and the operator's console
of the same run once it shows that trial at or after that time: console.png (1280 × 720).
Then the same
with the demo's display set to the ``hank`` preset, one window per screen, each holding the
same frame: view-hank-left.png, -centre, -right and -floor (750 × 600: the walls' 3.0 m ×
2.4 m). Last, ``bikesim view`` replays the single run's first trial from its file, paused at
:data:`REPLAY_T` with the free camera turned to look down on the crossing from behind the
rider: view-replay.png (1280 × 720), the replay's bar along its bottom.
"""

from __future__ import annotations

import argparse
import re
import signal
import sys
import tempfile
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from playwright.sync_api import Browser, Page, ViewportSize, sync_playwright

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from tests.display.browser import CHROMIUM_ARGS, chromium_path  # noqa: E402
from tests.display.live_run import SEEK_SCRIPT, live_run, replaying  # noqa: E402

DEMO = ROOT / "experiments" / "demo.yaml"
HOLD_T = 3.0
HOLD_TRIAL = 2
"""The moment held: 3.0 s into the demo's second trial (trial.index 2), when its far lane's
first car (a 3.0 s lag) crosses the rider's path 5 m ahead, the near lane's van has gone by
and the next vehicle on the near lane is on its way from the left."""
PACE = 0.25
"""Simulated seconds per wall-clock second. Slower than real time so that the four software-
rendered windows, opened one after another (each takes seconds to build the street on a busy
2-core machine), all join during the first trial and draw every frame, and so hold the same
one; the frames show the same simulated times at any pace."""
SINGLE: ViewportSize = {"width": 1280, "height": 720}
SCREEN: ViewportSize = {"width": 750, "height": 600}
HANK_SCREENS = ("left", "centre", "right", "floor")
HOLD_TIMEOUT_MS = 180_000
REPLAY_T = 1.6
"""The replay's moment: 1.6 s into the demo's first trial, when the near lane's first car
(a 2.0 s lag) is 4.5 m from the rider's path and the rider waits at the kerb."""
REPLAY_ORBIT = ((640, 300), (610, 355))
"""The drag [px] that turns the free camera from the eye to behind and above the rider."""
REPLAY_ZOOM = 1800
"""The wheel's turn (its deltaY [px]) that takes the free camera back from the crossing."""


def hank_demo(folder: Path) -> Path:
    """A copy of the demo experiment with the ``hank`` display (its scenario made absolute,
    since the copy lives elsewhere)."""
    text = DEMO.read_text()
    text, found = re.subn(r"^(\s*scenario:\s*)traffic/two-lane-street\s*$",
                          rf"\g<1>{ROOT / 'traffic' / 'two-lane-street'}", text, flags=re.MULTILINE)
    if found != 1:
        raise SystemExit(f"{DEMO}: no `scenario: traffic/two-lane-street` line to point at")
    path = folder / "demo-hank.yaml"
    path.write_text(text + "display: {preset: hank}\n")
    return path


@contextmanager
def serving(experiment: Path, out: Path) -> Iterator[str]:
    """``bikesim run EXPERIMENT --pace PACE --view 127.0.0.1:0`` until it prints its view's
    address; the run is stopped at the end."""
    with live_run(experiment, out, "--pace", str(PACE)) as run:
        yield run.url


def open_views(browser: Browser, urls: Sequence[str], viewport: ViewportSize) -> list[Page]:
    """Windows on ``urls``, each told at once (before the street is built, so during the first
    trial) to hold the first frame at or after :data:`HOLD_T` of trial :data:`HOLD_TRIAL`."""
    pages = []
    for url in urls:
        page = browser.new_context(viewport=viewport, device_scale_factor=1).new_page()
        page.goto(url)
        pages.append(page)
    for page in pages:
        page.wait_for_function("window.bikesimView !== undefined", timeout=HOLD_TIMEOUT_MS)
        page.evaluate(f"window.bikesimView.pauseAt({HOLD_T}, {HOLD_TRIAL})")
    return pages


def held(page: Page) -> dict[str, Any]:
    """Wait until the page holds its frame, with a vehicle in it, and a picture drawn."""
    page.wait_for_function(
        f"(s => s.paused && s.t >= {HOLD_T} && s.vehicles > 0)(window.bikesimView.state())",
        timeout=HOLD_TIMEOUT_MS)
    page.evaluate("new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))")
    state: dict[str, Any] = page.evaluate("window.bikesimView.state()")
    if not HOLD_T <= state["t"] < HOLD_T + 0.1:
        raise SystemExit(f"docs_screenshots: a window joined trial {HOLD_TRIAL} too late and "
                         f"holds t = {state['t']} s instead of {HOLD_T} s")
    return state


def console_picture(console: Page, path: Path) -> dict[str, Any]:
    """The console once it shows trial :data:`HOLD_TRIAL` at :data:`HOLD_T` or after, with a
    vehicle in its frame and the trial's status."""
    console.wait_for_function(
        f"(s => s.status !== null && s.trial === {HOLD_TRIAL} && s.t >= {HOLD_T} && "
        "s.vehicles > 0)(window.bikesimConsole.state())", timeout=HOLD_TIMEOUT_MS)
    console.evaluate("new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))")
    console.screenshot(path=path)
    shown: dict[str, Any] = console.evaluate("window.bikesimConsole.state()")
    return shown


def replay_picture(browser: Browser, trial: Path, path: Path) -> dict[str, Any]:
    """``bikesim view TRIAL``, paused at :data:`REPLAY_T` and seen from the free camera."""
    with replaying(trial) as (process, url):
        page = browser.new_context(viewport=SINGLE, device_scale_factor=1).new_page()
        page.goto(url)
        state = "window.bikesimView.state()"
        page.wait_for_function(f"{state}.replay !== null && {state}.t !== null",
                               timeout=HOLD_TIMEOUT_MS)
        page.click("#replay-play")  # pause
        page.wait_for_function(f"!{state}.replay.playing", timeout=HOLD_TIMEOUT_MS)
        page.evaluate(SEEK_SCRIPT, REPLAY_T)
        page.wait_for_function(f"{state}.t <= {REPLAY_T} && {state}.t > {REPLAY_T - 0.02}",
                               timeout=HOLD_TIMEOUT_MS)
        page.click("#replay-free")
        (x0, y0), (x1, y1) = REPLAY_ORBIT
        page.mouse.move(x0, y0)
        page.mouse.down()
        page.mouse.move(x1, y1, steps=12)
        page.mouse.up()
        page.mouse.wheel(0, REPLAY_ZOOM)
        page.evaluate("new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))")
        page.screenshot(path=path)
        shown: dict[str, Any] = page.evaluate(state)
        process.send_signal(signal.SIGINT)
        process.wait(timeout=30)
    return shown


def write_pictures(out: Path) -> list[Path]:
    out.mkdir(parents=True, exist_ok=True)
    written = []
    with tempfile.TemporaryDirectory() as work, sync_playwright() as playwright:
        folder = Path(work)
        browser = playwright.chromium.launch(executable_path=str(chromium_path()),
                                             headless=True, args=CHROMIUM_ARGS)
        try:
            with serving(DEMO, folder / "single") as url:
                [page] = open_views(browser, [url], SINGLE)
                console = browser.new_context(viewport=SINGLE, device_scale_factor=1).new_page()
                console.goto(url.replace("/view", "/console"))
                written.append(out / "console.png")
                shown = console_picture(console, written[-1])
                print(f"console: trial {shown['status']['trial']}, t = {shown['t']} s, "
                      f"{shown['vehicles']} vehicles", file=sys.stderr)
                state = held(page)
                written.append(out / "view-single.png")
                page.screenshot(path=written[-1])
                print(f"single: trial {state['trial']}, t = {state['t']} s, "
                      f"{state['vehicles']} vehicles", file=sys.stderr)
            with serving(hank_demo(folder), folder / "hank") as url:
                pages = dict(zip(HANK_SCREENS, open_views(
                    browser, [f"{url}?screen={name}" for name in HANK_SCREENS], SCREEN),
                    strict=True))
                states = {name: held(page) for name, page in pages.items()}
                seqs = {name: state["drawn_seq"] for name, state in states.items()}
                if len(set(seqs.values())) != 1:
                    raise SystemExit(f"docs_screenshots: the screens hold different frames: {seqs}")
                for name, page in pages.items():
                    written.append(out / f"view-hank-{name}.png")
                    page.screenshot(path=written[-1])
                print(f"hank: trial {states['centre']['trial']}, t = {states['centre']['t']} s, "
                      f"frame {seqs['centre']}", file=sys.stderr)
            [first_trial] = (folder / "single").glob("*/*/trial-001.mcap")
            written.append(out / "view-replay.png")
            state = replay_picture(browser, first_trial, written[-1])
            print(f"replay: t = {state['t']} s, {state['vehicles']} vehicles, "
                  f"{state['replay']['camera']} camera", file=sys.stderr)
        finally:
            browser.close()
    return written


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "img",
                        help="folder to write the pictures into (default docs/img)")
    args = parser.parse_args(argv)
    for path in write_pictures(args.out):
        print(f"{path} ({path.stat().st_size // 1024} KiB)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
