"""A real trial with ``--view``: the page shows its street and its cars where the camera model
puts them, the summary says how the view kept up, and a view server that dies costs frames,
never the trial."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from bikesim.display.camera import Camera
from bikesim.foundation.streams import VEHICLE_TYPES
from bikesim.record.mcap import read_trial
from tests.conftest import ROOT, run_cli
from tests.display.browser import VIEWPORT, BrowserPage, chromium, open_page
from tests.display.live_run import ARRIVAL_S, Subscriber, live_run, one_trial_experiment

__all__ = ["chromium", "open_page"]  # the fixtures

RED = np.array(VEHICLE_TYPES["car"].colour)


@contextmanager
def replaying(trial: Path) -> Iterator[str]:
    """``bikesim view TRIAL`` on a free port, and the address it serves."""
    process = subprocess.Popen([sys.executable, "-m", "bikesim", "view", str(trial), "--port",
                                "127.0.0.1:0"], cwd=ROOT, text=True, stdout=subprocess.PIPE,
                               stderr=subprocess.DEVNULL, env=dict(os.environ, COLUMNS="200"))
    try:
        assert process.stdout is not None
        match = re.search(r"at (http://\S+/view)", process.stdout.readline())
        assert match is not None
        yield match.group(1)
    finally:
        process.kill()
        process.wait()


def _summary(path: Path) -> dict[str, Any]:
    return read_trial(path, ["/trial/summary"]).messages["/trial/summary"][0][1]


def _events(path: Path) -> list[dict[str, Any]]:
    return [m for _, m in read_trial(path, ["/trial/events"]).messages["/trial/events"]]


def _held(view: BrowserPage) -> tuple[dict[str, Any], np.ndarray]:
    """The state and the picture of a page once it holds its frame."""
    view.page.wait_for_function("window.bikesimView.state().paused", timeout=30_000)
    time.sleep(0.2)  # the held frame is on screen
    return view.evaluate("window.bikesimView.state()"), view.screenshot()


def _camera(state: dict[str, Any]) -> Camera:
    camera = state["camera"]
    return Camera(tuple(camera["position"]), camera["heading"], camera["lean"],
                  camera["hfov_deg"], VIEWPORT["width"], VIEWPORT["height"])


def _inside(state: dict[str, Any], vehicle: str) -> tuple[float, float, float] | None:
    """A point inside the body of ``vehicle`` as drawn: 1 m behind its front, at half its
    height (any ray from the eye to it crosses the body's surface)."""
    kind = VEHICLE_TYPES["car"]
    for vid, x, y, _z, heading in state["drawn_vehicles"]:
        if vid == vehicle:
            back = 0.5 * kind.length - 1.0
            return (x + back * np.cos(heading), y + back * np.sin(heading), 0.75)
    return None


def _is_red(picture: np.ndarray, pixel: tuple[float, float]) -> bool:
    column, row = int(pixel[0]), int(pixel[1])
    patch = picture[row - 1:row + 2, column - 1:column + 2].reshape(-1, 3).astype(int)
    return bool(np.all(np.abs(patch - RED) <= 3))


def test_the_view_of_a_real_trial_shows_the_car_where_it_arrives_and_not_before(
        tmp_path: Path, open_page: Callable[[str], BrowserPage]) -> None:
    experiment = one_trial_experiment(tmp_path)
    with live_run(experiment, tmp_path / "runs", "--pace", "1") as run:
        # The window holds the first frame at or after the arrival; the trial starts once it
        # has joined.
        view = open_page(f"{run.url}?hold={ARRIVAL_S}")
        arrived, picture = _held(view)
        # While the trial is served (at its end the page loses its server and says so).
        assert view.errors == []
        assert run.wait() == 0, "".join(run.stderr)
    assert picture.std() > 20  # not blank
    trial = tmp_path / "runs" / "viewed" / "P01" / "trial-001.mcap"
    logged = next(e for e in _events(trial) if e["kind"] == "vehicle_arrive")
    assert logged["vehicle"] == "near.001"
    # The page was held on the first frame it drew at or after the logged arrival.
    assert logged["t"] <= arrived["t"] < logged["t"] + 0.017  # one frame period
    inside = _inside(arrived, "near.001")
    assert inside is not None
    pixel = _camera(arrived).project(inside)
    assert pixel is not None
    assert 0 <= pixel[0] < VIEWPORT["width"] and 0 <= pixel[1] < VIEWPORT["height"]
    assert _is_red(picture, pixel)
    # 1.7 s earlier the car was 19 m up the street, out of the view: not drawn there yet. The
    # replay of the trial shows that moment (it starts once the window has joined).
    with replaying(trial) as url:
        before_view = open_page(f"{url}?hold=0.3")
        early, early_picture = _held(before_view)
        assert before_view.errors == []
    assert 0.3 <= early["t"] < 0.3 + 0.017
    before = _inside(early, "near.001")
    projected = None if before is None else _camera(early).project(before)
    assert projected is None or not (0 <= projected[0] < VIEWPORT["width"])
    assert not _is_red(early_picture, pixel)
    display = _summary(trial)["display"]
    assert display["frames_sent"] > 0 and display["frames_dropped"] == 0
    assert display["frames_drawn"] > 0 and display["latency_p50_ms"] is not None
    assert display["latency_p50_ms"] <= display["latency_p99_ms"] <= display["latency_max_ms"]
    shown = run_cli("review", trial)
    assert "the participant's view" in shown.stdout


def test_a_view_server_killed_mid_trial_costs_frames_and_never_the_trial(tmp_path: Path) -> None:
    experiment = one_trial_experiment(tmp_path)
    unseen = run_cli("run", experiment, "--out", tmp_path / "unseen")
    assert unseen.returncode == 0, unseen.stderr
    with live_run(experiment, tmp_path / "seen", "--pace", "1") as run:
        watching = Subscriber(run.url)  # the first trial starts for it
        watching.wait_for_frames(30)  # into the trial
        os.kill(run.server_pid(), signal.SIGKILL)
        assert run.wait() == 0, "".join(run.stderr)
    seen = _summary(tmp_path / "seen" / "viewed" / "P01" / "trial-001.mcap")
    alone = _summary(tmp_path / "unseen" / "viewed" / "P01" / "trial-001.mcap")
    display = seen.pop("display")
    seen.pop("realtime", None)
    assert seen == alone  # the same trial, measure for measure
    assert display["frames_dropped"] > 0 and display["frames_sent"] > 0
    # Every frame of the trial, one per 17 ms, was either sent or counted as dropped.
    assert abs(display["frames_sent"] + display["frames_dropped"] - alone["duration"] / 0.017) <= 1
