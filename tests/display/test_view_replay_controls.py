"""``bikesim view``'s controls in a real browser against the real replay: pause holds the
frame, play carries on, a seek shows the recording's frame at that time, the speed sets how
fast the trial's time runs, the free camera leaves the eye and comes back to it exactly, and a
participant's live window has no controls at all."""

from __future__ import annotations

import re
import signal
import subprocess
import time
from collections.abc import Callable, Iterator
from contextlib import ExitStack
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from playwright.sync_api import Browser

from bikesim.display.replay import Recording, read_recording
from tests.display.browser import VIEWPORT, BrowserPage, chromium, open_page
from tests.display.live_run import SEEK_SCRIPT, live_run, one_trial_experiment, replaying
from tests.display.scene_server import near

__all__ = ["chromium", "open_page"]  # the fixtures

STATE = "window.bikesimView.state()"
BAR_ROWS = slice(0, VIEWPORT["height"] - 70)  # the picture above the replay's bar


@dataclass(frozen=True)
class Trial:
    """A trial run with --view, its recording, and what its live window showed."""

    path: Path
    recording: Recording
    live_state: dict[str, Any]
    live_bar_elements: int
    live_errors: list[str]


@pytest.fixture(scope="module")
def trial(tmp_path_factory: pytest.TempPathFactory, chromium: Browser) -> Trial:
    """One trial run with --view, watched by a participant's window for its whole length."""
    folder = tmp_path_factory.mktemp("replay-controls")
    with live_run(one_trial_experiment(folder), folder / "runs", "--pace", "1") as run:
        context = chromium.new_context(viewport=VIEWPORT, device_scale_factor=1)
        page = context.new_page()
        errors: list[str] = []
        page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
        page.on("pageerror", lambda error: errors.append(str(error)))
        page.goto(run.url)
        page.wait_for_function(f"{STATE}.t > 1.0", timeout=60_000)  # into the trial
        live_state = page.evaluate(STATE)
        bar_elements = page.evaluate("document.querySelectorAll('#replay-bar').length")
        served_errors = list(errors)  # at its end the page loses its server, and says so
        assert run.wait() == 0, "".join(run.stderr)
        context.close()
    path = folder / "runs" / "viewed" / "P01" / "trial-001.mcap"
    return Trial(path, read_recording(path), live_state, bar_elements, served_errors)


@dataclass
class Replay:
    process: subprocess.Popen[str]
    page: BrowserPage

    def state(self) -> dict[str, Any]:
        state: dict[str, Any] = self.page.evaluate(STATE)
        return state

    def sample(self) -> tuple[float, dict[str, Any]]:
        """The wall clock [s, monotonic] and the page's state at about the same moment: the
        middle of the round trip that read it."""
        before = time.monotonic()
        state = self.state()
        return (before + time.monotonic()) / 2, state

    def wait_for(self, condition: str, timeout_ms: float = 30_000) -> dict[str, Any]:
        """The page's state once ``condition`` (JavaScript, of ``s``, the state) holds."""
        self.page.page.wait_for_function(f"(() => {{ const s = {STATE}; return {condition}; }})()",
                                         timeout=timeout_ms)
        return self.state()

    def click(self, selector: str) -> None:
        self.page.page.click(selector)

    def seek(self, t: float) -> None:
        self.page.page.evaluate(SEEK_SCRIPT, t)

    def pause(self) -> dict[str, Any]:
        """Press pause; the state once the frames on their way have been drawn."""
        assert self.state()["replay"]["playing"]
        self.click("#replay-play")
        self.wait_for("!s.replay.playing")
        time.sleep(0.3)
        return self.state()


@pytest.fixture
def start_replay(trial: Trial, open_page: Callable[..., BrowserPage]) -> Iterator[
        Callable[..., Replay]]:
    """Start ``bikesim view`` on the trial at a speed and open its page."""
    with ExitStack() as processes:
        def start(speed: float = 1.0) -> Replay:
            process, url = processes.enter_context(replaying(trial.path, "--speed", str(speed)))
            replay = Replay(process, open_page(url))
            replay.wait_for("s.replay !== null && s.t !== null")
            return replay

        yield start


def frame_at(recording: Recording, t: float) -> dict[str, Any]:
    """The recorded frame on show at ``t`` [s]: the last one sent at or before it."""
    return [frame for frame in recording.frames if frame["t"] <= t][-1]


def drawn(frame: dict[str, Any]) -> list[list[Any]]:
    """A frame's vehicles as the page's state lists those it drew: [id, x, y, z, heading]."""
    return [[vid, x, y, z, heading] for vid, _type, x, y, z, heading, *_ in frame["vehicles"]]


def test_pause_holds_the_frame_play_resumes_and_a_seek_shows_the_recorded_frame(
        trial: Trial, start_replay: Callable[..., Replay]) -> None:
    replay = start_replay(speed=0.5)
    started = replay.state()
    assert started["replay"]["speed"] == 0.5 and started["replay"]["playing"]
    assert replay.page.page.input_value("#replay-speed") == "0.5"  # the bar starts at --speed
    duration = trial.recording.frames[-1]["t"]
    assert started["replay"]["duration"] == duration

    held = replay.pause()
    assert held["t"] == held["replay"]["t"]  # the frame the replay last sent
    time.sleep(1.0)
    later = replay.state()
    assert later["t"] == held["t"] and later["drawn_seq"] == held["drawn_seq"]
    # Paused, the page draws the recorded frame itself, nothing carried forward.
    assert later["drawn_vehicles"] == drawn(frame_at(trial.recording, held["t"]))

    replay.click("#replay-play")
    resumed = replay.wait_for(f"s.replay.playing && s.t > {held['t']}")
    time.sleep(1.0)
    assert replay.state()["t"] > resumed["t"] + 0.2  # half real time: 0.5 s of the trial

    # A seek while paused shows the recorded frame of that time: the street's vehicles where
    # the recording has them, and the eye where it was.
    replay.pause()
    target = 2.31  # between two frames; both cars are on the street then
    expected = frame_at(trial.recording, target)
    assert len(expected["vehicles"]) == 2
    replay.seek(target)
    shown = replay.wait_for(f"s.t === {expected['t']}")
    time.sleep(0.3)
    shown = replay.state()
    assert shown["t"] == expected["t"] and not shown["replay"]["playing"]
    assert shown["drawn_vehicles"] == drawn(expected)
    assert shown["camera"]["position"] == expected["eye"]
    assert replay.page.page.input_value("#replay-timeline") == str(expected["t"])
    shown_as = replay.page.evaluate(f"`${{{expected['t']}.toFixed(2)}} s / ${{{duration}.toFixed(2)}} s`")
    assert replay.page.page.inner_text("#replay-time") == shown_as

    # A seek while playing goes on from the recorded frame of that time.
    replay.click("#replay-play")
    replay.wait_for("s.replay.playing")
    back = frame_at(trial.recording, 0.8)
    replay.seek(0.8)
    after = replay.wait_for(f"s.t < {expected['t']}")
    assert back["t"] <= after["t"] < back["t"] + 1.0
    moving = frame_at(trial.recording, after["t"])
    assert after["t"] == moving["t"]  # a frame of the recording ...
    assert [row[0] for row in after["drawn_vehicles"]] == [row[0] for row in drawn(moving)]
    assert replay.page.errors == []


def test_touched_it_stays_paused_at_the_end_until_closed(
        trial: Trial, start_replay: Callable[..., Replay]) -> None:
    replay = start_replay(speed=1.0)
    last = trial.recording.frames[-1]
    replay.seek(last["t"] - 0.4)
    ended = replay.wait_for("!s.replay.playing", timeout_ms=20_000)
    time.sleep(1.0)
    assert replay.state()["t"] == last["t"] == ended["replay"]["t"]
    assert replay.process.poll() is None  # still open for the researcher
    replay.click("#replay-play")  # play at the end starts again
    replay.wait_for(f"s.replay.playing && s.t < {last['t'] - 1.0}")
    replay.process.send_signal(signal.SIGINT)  # the operator's Ctrl-C
    out, err = replay.process.communicate(timeout=30)
    assert replay.process.returncode == 0, err
    closed = re.search(r"closed after (\d+) frames", out)
    assert closed is not None and int(closed.group(1)) > 0, out
    assert replay.page.errors == []


def test_speed_two_runs_the_trial_twice_as_fast_as_the_wall_clock(
        trial: Trial, start_replay: Callable[..., Replay]) -> None:
    replay = start_replay(speed=1.0)
    replay.page.page.select_option("#replay-speed", "2")
    replay.wait_for("s.replay.speed === 2")
    replay.seek(0.3)
    replay.wait_for("s.t >= 0.3 && s.t < 1.0")
    # The page's drawn frame, sampled every 0.1 s or so for 1.5 s of wall time: the slope of its t
    # against the wall clock. Its frame rate blurs each sample by tens of milliseconds on a
    # loaded machine; the fit over them all much less.
    samples = []
    for _ in range(15):
        samples.append(replay.sample())
        time.sleep(0.1)
    walls = np.array([wall for wall, _ in samples])
    times = np.array([state["t"] for _, state in samples])
    assert times[-1] < trial.recording.frames[-1]["t"]  # all of it before the trial's end
    rate = float(np.polyfit(walls - walls[0], times, 1)[0])
    assert 1.6 <= rate <= 2.4, rate
    then = samples[-1][1]
    assert then["replay"]["speed"] == 2 and replay.page.page.input_value("#replay-speed") == "2"
    assert replay.page.errors == []


def _translation(matrix: list[float]) -> np.ndarray:
    return np.array(matrix[12:15])


def test_the_free_camera_leaves_the_eye_and_the_eye_comes_back_exactly(
        trial: Trial, start_replay: Callable[..., Replay]) -> None:
    replay = start_replay(speed=1.0)
    replay.pause()
    frame = frame_at(trial.recording, 2.31)
    replay.seek(2.31)
    replay.wait_for(f"s.t === {frame['t']}")
    time.sleep(0.3)
    eye = replay.state()
    eye_picture = replay.page.screenshot(Path("/tmp/view-replay-eye.png"))[BAR_ROWS]
    assert eye["shown_camera"]["mode"] == "eye" and eye["replay"]["camera"] == "eye"
    assert list(_translation(eye["shown_camera"]["matrix_world"])) == frame["eye"]

    replay.click("#replay-free")
    mouse = replay.page.page.mouse
    mouse.move(400, 150)
    mouse.down()
    mouse.move(300, 210, steps=12)  # orbit: round to the left and up
    mouse.up()
    mouse.wheel(0, 600)  # zoom out
    time.sleep(0.5)
    free = replay.state()
    free_picture = replay.page.screenshot(Path("/tmp/view-replay-free.png"))[BAR_ROWS]
    assert free["shown_camera"]["mode"] == "free" and free["replay"]["camera"] == "free"
    moved = np.linalg.norm(_translation(free["shown_camera"]["matrix_world"]) - frame["eye"])
    assert moved > 1.0, moved
    assert not np.array_equal(free_picture, eye_picture)
    # The free camera sees the rider, whom the eye never does.
    rider = free["replay"]["rider_colour"]
    assert near(free_picture, rider).sum() > 100 and not near(eye_picture, rider).any()
    assert free["t"] == frame["t"]  # still paused on the same frame
    # The eye's own camera never moved: the state's camera is still the rider's eye.
    assert free["camera"] == eye["camera"]

    replay.click("#replay-eye")
    time.sleep(0.5)
    back = replay.state()
    assert back["shown_camera"] == eye["shown_camera"]
    assert np.array_equal(replay.page.screenshot()[BAR_ROWS], eye_picture)
    assert replay.page.errors == [] and replay.page.warnings == []


def test_a_participants_live_window_shows_no_replay_controls(trial: Trial) -> None:
    assert trial.live_state["replay"] is None
    assert trial.live_bar_elements == 0
    assert trial.live_state["shown_camera"]["mode"] == "eye"
    assert trial.live_errors == []
