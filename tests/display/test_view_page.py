"""The built-in view in a real browser (Debian's Chromium, software WebGL) against the real view
server: it builds the street from the world message, draws each frame from the participant's
eye with the camera the world describes, and reports what it drew on the server's clock."""

from __future__ import annotations

import math
import os
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from numpy.typing import NDArray

from bikesim.display.camera import Camera
from tests.conftest import ROOT
from tests.display.browser import VIEWPORT, chromium, open_page
from tests.display.scene_server import (
    EYE_HEIGHT,
    RED_CAR,
    VEHICLE_TYPES,
    View,
    near,
    start_view,
    street_world,
    vehicle,
)

__all__ = ["chromium", "open_page", "start_view"]  # the fixtures this module uses

WIDTH, HEIGHT = VIEWPORT["width"], VIEWPORT["height"]
# The rider in the eastbound lane, 20 m behind the crossing, looking east along the street.
EYE = (-20.0, -1.75, EYE_HEIGHT)
CAR_LENGTH = VEHICLE_TYPES["car"]["length"]
CAR_WIDTH = VEHICLE_TYPES["car"]["width"]
CAR_HEIGHT = VEHICLE_TYPES["car"]["height"]


def project(state: dict[str, Any], point: tuple[float, float, float]) -> tuple[float, float]:
    """Where the page's camera, as its state describes it, draws a point in front of the eye."""
    camera = state["camera"]
    pixel = Camera(tuple(camera["position"]), camera["heading"], camera["lean"],
                   camera["hfov_deg"], WIDTH, HEIGHT).project(point)
    assert pixel is not None
    return pixel


def test_the_page_draws_the_street_with_no_console_errors(
        start_view: Callable[[dict[str, Any]], View]) -> None:
    world = street_world()
    view = start_view(world)
    view.show(eye=EYE, vehicles=[vehicle("c1", "car", 0.0, -1.75)])
    state = view.state()
    assert state["connected"] and state["protocol_version"] == 1
    assert state["trial"] == world["trial"]
    assert state["vehicles"] == 1
    assert state["antialias"] is False  # SwiftShader is a software renderer
    assert state["roadside"]["trees"] > 0 and state["roadside"]["posts"] > 0
    camera = state["camera"]
    assert camera["position"] == list(EYE) and camera["heading"] == 0 and camera["lean"] == 0
    assert camera["aspect"] == pytest.approx(WIDTH / HEIGHT)
    assert camera["vfov_deg"] == pytest.approx(math.degrees(
        2 * math.atan(math.tan(math.radians(world["display"]["hfov_deg"] / 2)) / (WIDTH / HEIGHT))))
    assert (camera["near"], camera["far"]) == (world["display"]["near"], world["display"]["far"])

    image = view.page.screenshot(Path("/tmp/view-street.png"))
    assert image.shape == (HEIGHT, WIDTH, 3)
    assert image.std() > 20
    palette = state["palette"]
    for surface in ("sky", "road", "grass", "pavement", "marking"):
        assert near(image, palette[surface]).mean() > 0.002, surface
    # The sky above the horizon (the eye row), the road below it in the middle.
    assert near(image[: HEIGHT // 4], palette["sky"]).mean() > 0.9
    assert near(image[-HEIGHT // 8:, WIDTH // 2 - 40: WIDTH // 2 + 40], palette["road"]).mean() > 0.5
    assert view.page.errors == [] and view.page.warnings == []


def test_a_car_ahead_shows_its_colour_where_the_camera_projects_it_and_none_when_behind(
        start_view: Callable[[dict[str, Any]], View]) -> None:
    view = start_view(street_world())
    car_x = 0.0
    view.show(eye=EYE, vehicles=[vehicle("c1", "car", car_x, -1.75)])
    state = view.state()
    assert state["drawn_vehicles"] == [["c1", car_x, -1.75, 0, 0]]
    image = view.page.screenshot(Path("/tmp/view-car-ahead.png"))
    red = near(image, RED_CAR)
    rear = car_x - CAR_LENGTH / 2
    # The middle of the rear face, three quarters of the way up (above the wheels and lights).
    column, row = project(state, (rear, -1.75, 0.75 * CAR_HEIGHT))
    c, r = round(column), round(row)
    assert red[r - 2: r + 3, c - 2: c + 3].all()
    # Its top edge and its sides are where the car's height and width put them.
    _, top = project(state, (rear, -1.75, CAR_HEIGHT))
    assert red[round(top) + 2, c] and not red[round(top) - 2, c]
    for side in (-1, 1):
        edge, _ = project(state, (rear, -1.75 + side * CAR_WIDTH / 2, 0.75 * CAR_HEIGHT))
        inwards = 1 if edge < column else -1
        assert red[r, round(edge) + 2 * inwards] and not red[r, round(edge) - 2 * inwards]

    view.show(eye=EYE, vehicles=[vehicle("c1", "car", EYE[0] - 20.0, -1.75)])
    assert view.state()["vehicles"] == 1
    behind = view.page.screenshot(Path("/tmp/view-car-behind.png"))
    assert not near(behind, RED_CAR).any()
    assert view.page.errors == []


def _sky_line(image: NDArray[np.uint8], sky: list[int], column: int) -> int:
    """The first row from the top in ``column`` that is not sky."""
    return int(np.argmin(near(image[:, column], sky)))


@pytest.mark.parametrize("lean", [0.0, 0.2, -0.2])
def test_a_lean_to_the_right_rolls_the_horizon_so_that_its_right_end_rises(
        start_view: Callable[[dict[str, Any]], View], lean: float) -> None:
    """Rolling a pinhole camera by φ about its line of sight turns the picture by φ about its
    centre, so the horizon's slope in pixels is −tan φ (rows count downwards) for a lean to
    the right. No kerbs, so no roadside objects stand above the horizon."""
    view = start_view(street_world(kerbs=False))
    view.show(eye=EYE, lean=lean)
    assert view.state()["camera"]["lean"] == lean
    image = view.page.screenshot(Path(f"/tmp/view-lean-{lean:+.1f}.png"))
    sky = view.state()["palette"]["sky"]
    left, right = WIDTH // 4, 3 * WIDTH // 4
    slope = (_sky_line(image, sky, right) - _sky_line(image, sky, left)) / (right - left)
    assert slope == pytest.approx(-math.tan(lean), abs=0.01)


def test_a_paused_view_keeps_its_picture_and_takes_frames_again_when_resumed(
        start_view: Callable[[dict[str, Any]], View]) -> None:
    view = start_view(street_world())
    view.show(eye=EYE, vehicles=[vehicle("c1", "car", 0.0, -1.75)])
    before = view.page.screenshot()
    shown = view.state()["drawn_seq"]
    view.page.evaluate("window.bikesimView.pause()")
    shown_relayed = relayed = view.server.reports("server", 2.0)[-1]["frames_relayed"]
    for _ in range(10):
        view.send(eye=EYE, vehicles=[vehicle("c1", "car", -10.0, -1.75)])
        time.sleep(0.02)
    # The frames reached the page (the server relayed them), and it drew none of them.
    deadline = time.monotonic() + 5.0
    while relayed < shown_relayed + 10 and time.monotonic() < deadline:
        relayed = max(r["frames_relayed"] for r in view.server.reports("server", 1.5))
    assert relayed >= shown_relayed + 10
    view.next_animation_frames()
    state = view.state()
    assert state["paused"] and state["drawn_seq"] == shown
    assert (view.page.screenshot() == before).all()

    view.page.evaluate("window.bikesimView.resume()")
    view.show(eye=EYE, vehicles=[vehicle("c1", "car", -10.0, -1.75)])
    after = view.page.screenshot()
    assert near(after, RED_CAR).sum() > 2 * near(before, RED_CAR).sum()  # nearer, so larger


def test_the_page_reports_each_drawn_frame_on_the_servers_clock(
        start_view: Callable[[dict[str, Any]], View]) -> None:
    view = start_view(street_world())
    sent, drawn = view.send_until_drawn(5, eye=EYE, vehicles=[vehicle("c1", "car", 0.0, -1.75, speed=8.0)])
    assert len(drawn) >= 5
    for report in drawn:
        original = sent[report["seq"]]
        assert report["screen"] == "centre"
        assert (report["tick"], report["mono_ns"]) == (original["tick"], original["mono_ns"])
        assert 0 < report["drawn_ns"] - report["mono_ns"] < 1_000_000_000
    assert view.page.errors == []


def test_vehicles_that_leave_the_stream_are_removed_and_an_end_brings_the_wait_back(
        start_view: Callable[[dict[str, Any]], View]) -> None:
    view = start_view(street_world())
    view.show(eye=EYE, vehicles=[vehicle("c1", "car", 0.0, -1.75), vehicle("v1", "van", 30.0, 1.75)])
    assert view.state()["vehicles"] == 2
    view.show(eye=EYE, vehicles=[vehicle("v1", "van", 25.0, 1.75)])
    state = view.state()
    assert state["vehicles"] == 1 and [v[0] for v in state["drawn_vehicles"]] == ["v1"]
    assert view.page.page.locator("#status").is_hidden()

    view.server.send_loop_message({"type": "end", "version": 1, "tick": 99, "outcome": "crossed"})
    view.page.page.wait_for_function("!window.bikesimView.state().world_received")
    status = view.page.page.locator("#status")
    assert status.is_visible() and status.inner_text() == "waiting for the trial"
    assert view.state()["vehicles"] == 0


@pytest.mark.parametrize(("ci", "outcome"), [(None, "1 skipped"), ("true", "1 error")])
def test_without_the_browser_the_page_tests_skip_but_under_ci_they_fail(
        ci: str | None, outcome: str) -> None:
    env = {k: v for k, v in os.environ.items() if k != "CI"}
    env["BIKESIM_CHROMIUM"] = "/nonexistent/chromium"
    if ci is not None:
        env["CI"] = ci
    done = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
         f"{__file__}::test_the_page_draws_the_street_with_no_console_errors"],
        cwd=ROOT, env=env, capture_output=True, text=True, timeout=120, check=False)
    assert outcome in done.stdout, done.stdout
    assert (done.returncode == 0) == (ci is None)
    assert "no Chromium at /nonexistent/chromium" in done.stdout


def test_motion_is_carried_forward_from_the_newest_frame_for_at_most_50_ms(
        start_view: Callable[[dict[str, Any]], View]) -> None:
    """With no newer frame, the eye moves on along its last two frames' velocity and each
    vehicle at its own speed and heading, until 50 ms after the newest frame arrived."""
    view = start_view(street_world())
    step, dt, speed = 0.1, 0.016, 10.0  # the eye's 0.1 m per frame, 16 ms apart: 6.25 m/s
    first = view.send(eye=EYE, vehicles=[vehicle("c1", "car", 0.0, -1.75, speed=speed)], dt=dt)
    moved = (EYE[0] + step, EYE[1], EYE[2])
    last = view.send(eye=moved, vehicles=[vehicle("c1", "car", 0.0, -1.75, speed=speed)], dt=dt)
    view.page.page.wait_for_function(f"window.bikesimView.state().drawn_seq === {last['seq']}")
    time.sleep(0.3)
    view.next_animation_frames()
    state = view.state()
    cap = 0.05
    velocity = step / (last["t"] - first["t"])
    assert state["camera"]["position"][0] == pytest.approx(moved[0] + velocity * cap, abs=1e-9)
    assert state["camera"]["position"][1:] == pytest.approx(list(moved[1:]))
    assert state["drawn_vehicles"][0][1] == pytest.approx(speed * cap, abs=1e-9)


def test_from_the_kerb_looking_across_the_near_lane_fills_the_bottom_of_the_view(
        start_view: Callable[[dict[str, Any]], View]) -> None:
    """The near lane runs past the eye to both sides. Drawn as a few 200 m triangles, with a
    corner nearly level with the eye far to the side, SwiftShader lost it and showed the grass
    beneath; surfaces are drawn in short pieces."""
    view = start_view(street_world())
    eye = (6.0, -3.8, EYE_HEIGHT)  # on the pavement, clear of the crossing band (|x| < 1 m)
    view.show(eye=eye, heading=math.pi / 2)
    state = view.state()
    image = view.page.screenshot(Path("/tmp/view-across.png"))
    # The bottom row sees the road surface eye_z / tan(vfov/2) ahead and as far to either side:
    # inside the near lane (−3.5 < y < 0), clear of the crossing band and the centre dashes.
    reach = EYE_HEIGHT / math.tan(math.radians(state["camera"]["vfov_deg"]) / 2)
    assert -3.5 < eye[1] + reach < -0.2 and eye[0] - reach > 1.0
    assert near(image[-3:], state["palette"]["road"]).mean() > 0.95


def test_pause_at_holds_the_first_frame_at_or_after_the_time_on_every_page(
        start_view: Callable[..., View]) -> None:
    """Two pages on one stream, told the same time, hold the same frame: the first sent with
    t ≥ T (frames 16 ms apart, sent slowly enough that the server skips none)."""
    first = start_view(street_world())
    second = start_view(None)
    pause_at = 0.2
    for view in (first, second):
        view.page.evaluate(f"window.bikesimView.pauseAt({pause_at})")
    sent = []
    for _ in range(25):
        sent.append(first.send(eye=EYE, vehicles=[vehicle("c1", "car", 0.0, -1.75, speed=8.0)]))
        time.sleep(0.03)
    expected = next(message for message in sent if message["t"] >= pause_at)
    assert expected["seq"] < sent[-1]["seq"]  # frames after it came, and were not taken
    for view in (first, second):
        view.page.page.wait_for_function(
            f"window.bikesimView.state().drawn_seq === {expected['seq']}")
        view.next_animation_frames()
        state = view.state()
        assert state["paused"] and state["drawn_seq"] == expected["seq"]
        assert state["t"] == expected["t"]
        # Held at the frame's own pose: nothing carried forward.
        assert state["drawn_vehicles"][0][1] == 0.0
        assert state["frames_received"] == expected["seq"] + 1


def test_the_sync_patch_shows_each_drawn_frames_patch_in_its_corner(
        start_view: Callable[..., View]) -> None:
    size = 40
    view = start_view(street_world(sync_patch={"corner": "top_right", "size_px": size,
                                               "period_s": 1.0}))
    view.show(eye=EYE, patch=0)
    black = view.page.screenshot()
    patch = black[:size, WIDTH - size:]
    assert (patch == 0).all()
    # Just outside the patch, the sky.
    assert near(black[size + 2: size + 4, WIDTH - size - 4: WIDTH - size - 2],
                view.state()["palette"]["sky"]).all()
    view.show(eye=EYE, patch=1)
    white = view.page.screenshot()
    assert (white[:size, WIDTH - size:] == 255).all()
    view.page.evaluate("window.bikesimView.pause()")
    for _ in range(3):
        view.send(eye=EYE, patch=0)
    time.sleep(0.2)
    view.next_animation_frames()
    assert (view.page.screenshot()[:size, WIDTH - size:] == 255).all()  # paused: it stays


def test_the_extrapolation_cap_is_the_worlds_max_extrapolation_s(
        start_view: Callable[..., View]) -> None:
    cap = 0.12
    view = start_view(street_world(max_extrapolation_s=cap))
    speed = 10.0
    last = view.send(eye=EYE, vehicles=[vehicle("c1", "car", 0.0, -1.75, speed=speed)])
    view.page.page.wait_for_function(f"window.bikesimView.state().drawn_seq === {last['seq']}")
    time.sleep(0.4)
    view.next_animation_frames()
    assert view.state()["drawn_vehicles"][0][1] == pytest.approx(speed * cap, abs=1e-9)


def test_pause_at_a_later_trial_waits_for_it_and_a_paused_view_keeps_its_trial(
        start_view: Callable[..., View]) -> None:
    first = street_world()
    view = start_view(first)
    view.page.evaluate("window.bikesimView.pauseAt(0.05, 1)")  # trial.index 1; this is 0
    for _ in range(8):
        view.send(eye=EYE)
        time.sleep(0.02)
    view.page.page.wait_for_function(f"window.bikesimView.state().drawn_seq === {view.seq - 1}")
    assert not view.state()["paused"]
    second = street_world()
    second["trial"] = {**first["trial"], "index": 1}
    view.server.send_loop_message(second)
    view.page.page.wait_for_function("window.bikesimView.state().trial.index === 1")
    view.seq = 0
    sent = []
    for _ in range(8):
        sent.append(view.send(eye=EYE, vehicles=[vehicle("c1", "car", 0.0, -1.75)]))
        time.sleep(0.02)
    expected = next(message for message in sent if message["t"] >= 0.05)
    view.page.page.wait_for_function(f"window.bikesimView.state().drawn_seq === {expected['seq']}")
    view.next_animation_frames()
    assert view.state()["paused"] and view.state()["trial"]["index"] == 1
    picture = view.page.screenshot()
    # The trial ends while the view is paused: it keeps the picture until resumed.
    view.server.send_loop_message({"type": "end", "version": 1, "tick": 99, "outcome": "cleared"})
    time.sleep(0.3)
    view.next_animation_frames()
    assert view.state()["world_received"] and view.state()["drawn_seq"] == expected["seq"]
    assert (view.page.screenshot() == picture).all()
    view.page.evaluate("window.bikesimView.resume()")
    view.page.page.wait_for_function("!window.bikesimView.state().world_received")
    assert view.page.page.locator("#status").inner_text() == "waiting for the trial"
