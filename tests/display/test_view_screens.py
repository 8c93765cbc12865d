"""The ``hank`` preset in a real browser: each window draws one screen of the room with the
off-axis view from the eye through that screen's rectangle, so that the cars land where the
screen's camera model (bikesim.display.camera.ScreenCamera) puts them and the pictures of
neighbouring screens meet at their shared edge."""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from numpy.typing import NDArray
from playwright.sync_api import ViewportSize

from bikesim.display.camera import ScreenCamera, world_corner
from tests.display.browser import chromium, open_page
from tests.display.scene_server import (
    EYE_HEIGHT,
    RED_CAR,
    VEHICLE_TYPES,
    View,
    hank_screens,
    near,
    start_view,
    street_world,
    vehicle,
)

__all__ = ["chromium", "open_page", "start_view"]  # the fixtures this module uses

# The walls are 3.0 m wide and 2.4 m high: a window of the same aspect.
SCREEN_VIEWPORT: ViewportSize = {"width": 750, "height": 600}
WIDTH, HEIGHT = SCREEN_VIEWPORT["width"], SCREEN_VIEWPORT["height"]
# The rider in the eastbound lane, 20 m before the crossing, looking east along the street.
EYE = (-20.0, -1.75, EYE_HEIGHT)
CAR = VEHICLE_TYPES["car"]


def hank_world() -> dict[str, Any]:
    """The street with the hank room's screens; no kerbs, so no roadside objects hide the cars."""
    return street_world(kerbs=False, preset="hank", screens=hank_screens())


def screen_camera(screen: str, eye: tuple[float, float, float] = EYE) -> ScreenCamera:
    corners = next(s["corners"] for s in hank_screens() if s["name"] == screen)
    return ScreenCamera.from_rider_frame(eye, 0.0, corners, WIDTH, HEIGHT)


def pixel(camera: ScreenCamera, point: tuple[float, float, float]) -> tuple[int, int]:
    projected = camera.project(point)
    assert projected is not None
    column, row = round(projected[0]), round(projected[1])
    assert 2 <= column < WIDTH - 2 and 2 <= row < HEIGHT - 2, (column, row)
    return column, row


def rider_point(x: float, y: float) -> tuple[float, float]:
    """A point of the road given in the rider frame, in the world."""
    wx, wy, _ = world_corner(EYE, 0.0, (x, y, 0.0))
    return wx, wy


def red_rows(column: NDArray[np.uint8]) -> tuple[int, int]:
    rows = np.flatnonzero(near(column[:, None], RED_CAR)[:, 0])
    assert rows.size > 10
    return int(rows[0]), int(rows[-1])


@pytest.mark.parametrize(("screen", "car_at", "face"), [
    # Ahead, on the centre wall: its rear faces the eye.
    ("centre", (10.0, 0.0), (-CAR["length"] / 2, 0.0)),
    # Beside the rider, on the left wall: its right side faces the eye.
    ("left", (0.0, 5.0), (0.0, -CAR["width"] / 2)),
])
def test_each_screen_draws_a_car_where_its_screen_camera_projects_it(
        start_view: Callable[..., View], screen: str, car_at: tuple[float, float],
        face: tuple[float, float]) -> None:
    view = start_view(hank_world(), screen, SCREEN_VIEWPORT)
    x, y = rider_point(*car_at)
    view.show(eye=EYE, vehicles=[vehicle("c1", "car", x, y)])
    state = view.state()
    assert state["error"] is None and state["camera"]["screen"] == screen
    image = view.page.screenshot(Path(f"/tmp/view-hank-car-{screen}.png"))
    red = near(image, RED_CAR)
    camera = screen_camera(screen)
    fx, fy = x + face[0], y + face[1]
    c, r = pixel(camera, (fx, fy, 0.75 * CAR["height"]))
    assert red[r - 2: r + 3, c - 2: c + 3].all()
    # Above the roof, over the face the eye sees: no car.
    c, r = pixel(camera, (fx, fy, CAR["height"] + 0.3))
    assert not red[r - 2: r + 3, c - 2: c + 3].any()
    assert view.page.errors == []


def test_a_car_across_the_left_and_centre_screens_meets_itself_at_their_edge(
        start_view: Callable[..., View]) -> None:
    """The car stands on the line where the left wall meets the centre one (x = y in the
    rider frame). Both windows hold the same frame; the car's red in the left picture's last
    column and in the centre picture's first column spans the same rows, within 2 px."""
    left = start_view(hank_world(), "left", SCREEN_VIEWPORT)
    centre = start_view(None, "centre", SCREEN_VIEWPORT)
    x, y = rider_point(5.0, 5.0)
    for window in (left, centre):
        window.page.evaluate("window.bikesimView.pauseAt(0.05)")
    held = None
    for _ in range(6):
        sent = left.send(eye=EYE, vehicles=[vehicle("c1", "car", x, y)])
        if held is None and sent["t"] >= 0.05:
            held = sent["seq"]
        time.sleep(0.03)  # slowly enough that the server skips none for either window
    for window in (left, centre):
        window.page.page.wait_for_function(f"window.bikesimView.state().drawn_seq === {held}")
        window.next_animation_frames()
        assert window.state()["paused"]
    left_image = left.page.screenshot(Path("/tmp/view-hank-edge-left.png"))
    centre_image = centre.page.screenshot(Path("/tmp/view-hank-edge-centre.png"))
    assert near(left_image, RED_CAR).sum() > 500 and near(centre_image, RED_CAR).sum() > 500
    left_top, left_bottom = red_rows(left_image[:, -1])
    centre_top, centre_bottom = red_rows(centre_image[:, 0])
    assert abs(left_top - centre_top) <= 2 and abs(left_bottom - centre_bottom) <= 2
    print(f"edge rows: left {left_top}–{left_bottom}, centre {centre_top}–{centre_bottom}")


def test_the_floor_shows_the_road_and_its_centre_line_under_the_eye(
        start_view: Callable[..., View]) -> None:
    eye = (-20.0, -0.5, EYE_HEIGHT)  # beside the centre line's dash from x = −20 to −17
    view = start_view(hank_world(), "floor", SCREEN_VIEWPORT)
    view.show(eye=eye)
    image = view.page.screenshot(Path("/tmp/view-hank-floor.png"))
    palette = view.state()["palette"]
    assert near(image, palette["road"]).mean() > 0.8
    camera = screen_camera("floor", eye)
    c, r = pixel(camera, (-19.0, 0.0, 0.0))  # on the dash
    assert near(image[r - 1: r + 2, c - 1: c + 2], palette["marking"]).all()
    c, r = pixel(camera, (-19.0, -0.5, 0.0))  # beside it, the road
    assert near(image[r - 1: r + 2, c - 1: c + 2], palette["road"]).all()
    assert near(image, palette["sky"]).sum() == 0
    assert math.isclose(view.state()["camera"]["lean"], 0.0)


def test_an_unknown_screen_says_which_screens_there_are(start_view: Callable[..., View]) -> None:
    view = start_view(hank_world(), "ceiling", SCREEN_VIEWPORT)
    view.page.page.wait_for_function("window.bikesimView.state().error !== null")
    error = view.state()["error"]
    assert error["code"] == "screen"
    status = view.page.page.locator("#status")
    assert status.is_visible()
    assert '"ceiling"' in status.inner_text() and "left, centre, right, floor" in status.inner_text()
    assert status.inner_text() == error["message"]
    assert view.page.errors == []
