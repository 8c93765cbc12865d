"""The ``hmd`` preset: a WebXR ``immersive-vr`` headset where the browser offers one, else the
single-screen view with a line that says why.

The settings are checked through the real ``bikesim validate``. The page runs in Debian's
headless Chromium, which offers no headset (the page's own ``navigator.xr`` says so, and the
test asks it first): the page must say so, draw the street from the eye as the camera model
projects it, and keep reporting each drawn frame, with no console errors. Chromium here has no
WebXR device to present to (its Linux build has no OpenXR runtime, and its WebXR Test API,
``navigator.xr.test``, needs the mojom bindings a Chromium build generates for its web tests),
so no session runs here: what a presenting headset's view would be is tested through the
page's own composition of the eye pose and a head pose.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest
from playwright.sync_api import Browser

from bikesim.display.camera import Camera
from bikesim.display.protocol import decode, encode
from bikesim.display.settings import DisplaySettings
from bikesim.display.world import RiddenVehicle, eye_height, world_message
from bikesim.foundation.network import read_lanes
from bikesim.traffic.scenario import load_scenario
from tests.conftest import TWO_LANE_STREET, run_cli
from tests.display.browser import CHROMIUM_ARGS, VIEWPORT, chromium, chromium_path, open_page
from tests.display.scene_server import (
    EYE_HEIGHT,
    RED_CAR,
    VEHICLE_TYPES,
    View,
    near,
    running_server,
    start_view,
    street_world,
    vehicle,
)
from tests.protocol.test_bad_input import assert_one_line_error, demo_copy, place

__all__ = ["chromium", "open_page", "start_view"]  # the fixtures this module uses

WIDTH, HEIGHT = VIEWPORT["width"], VIEWPORT["height"]
# The rider in the eastbound lane, 20 m before the crossing, looking east along the street.
EYE = (-20.0, -1.75, EYE_HEIGHT)
CAR = VEHICLE_TYPES["car"]
NOTICE = "this browser offers no immersive-vr headset: "


def hmd_world() -> dict[str, Any]:
    return street_world(preset="hmd", screens=[])


def with_display(section: str) -> str:
    """demo.yaml with a ``display:`` section of these (indented) lines appended."""
    return demo_copy() + "display:\n" + section


# -- the settings ---------------------------------------------------------------------------

def test_a_headset_display_is_accepted_and_its_world_has_no_screens(tmp_path: Path) -> None:
    file = tmp_path / "hmd.yaml"
    file.write_text(with_display("  preset: hmd\n  eye_height: 1.2\n  sound: {car: false}\n"),
                    encoding="utf-8")
    result = run_cli("validate", file, cwd=tmp_path)
    assert result.returncode == 0, result.stderr

    settings = DisplaySettings(preset="hmd")
    scenario = load_scenario(TWO_LANE_STREET)
    message = decode(encode(world_message(
        {"experiment": "e", "participant": "P01", "index": 0},
        read_lanes(scenario.net_file).values(), scenario.crossings, scenario.path,
        RiddenVehicle("bicycle", 1.75, 0.6), settings, 60.0, roadside_seed=7,
        eye=eye_height(settings))))
    assert message["display"]["preset"] == "hmd"
    assert message["display"]["screens"] == []
    # The page without a headset draws the single view at the field's default.
    assert message["display"]["hfov_deg"] == DisplaySettings.model_fields["hfov_deg"].default


@pytest.mark.parametrize(("lines", "marker", "at", "field", "problem"), [
    ("  preset: hmd\n  hfov_deg: 100\n", "hfov_deg: 100", "100", "display.hfov_deg",
     "a headset's own optics set its field of view; leave hfov_deg out with preset hmd"),
    # The order in the file does not matter.
    ("  hfov_deg: 100\n  preset: hmd\n", "hfov_deg: 100", "100", "display.hfov_deg",
     "leave hfov_deg out with preset hmd"),
    ("  preset: hmd\n  sync_patch: {corner: top_left}\n", "sync_patch:", "sync_patch",
     "display.sync_patch",
     "the patch is drawn on the page, which a headset does not show; leave sync_patch out "
     "with preset hmd"),
], ids=["hfov_deg", "hfov_deg-before-preset", "sync_patch"])
def test_a_field_that_does_nothing_with_a_headset_is_one_line(
        tmp_path: Path, lines: str, marker: str, at: str, field: str, problem: str) -> None:
    text = with_display(lines)
    file = tmp_path / "bad.yaml"
    file.write_text(text, encoding="utf-8")
    line = assert_one_line_error(run_cli("validate", file, cwd=tmp_path),
                                 f"{file}:{place(text, marker, at)}: ", f": {field}: ", problem)
    assert "more problems" not in line
    # The same fields are taken with a screen.
    file.write_text(text.replace("preset: hmd", "preset: single"), encoding="utf-8")
    result = run_cli("validate", file, cwd=tmp_path)
    assert result.returncode == 0, result.stderr


# -- the page in a browser that offers no headset ------------------------------------------

def test_without_a_headset_the_page_says_so_and_draws_the_single_view(
        start_view: Callable[[dict[str, Any]], View]) -> None:
    world = hmd_world()
    view = start_view(world)
    page = view.page.page
    offered = view.page.evaluate(
        "navigator.xr ? navigator.xr.isSessionSupported('immersive-vr') : null")
    assert offered is False, "this Chromium offers a headset: the presenting path can be tested"
    page.wait_for_function("window.bikesimView.state().xr === 'unavailable'")
    notice = page.locator("#xr-notice")
    assert notice.is_visible()
    text = notice.inner_text()
    assert text.startswith(NOTICE) and 'isSessionSupported("immersive-vr") is false' in text
    assert "\n" not in text
    # One line in this window: less than one and a half lines of its text (13 px, 1.4 line
    # height) with its padding (6 px above and below).
    box = notice.bounding_box()
    assert box is not None and box["height"] < 1.5 * 13 * 1.4 + 12, box
    assert not page.locator("#enter-vr").is_visible()

    view.show(eye=EYE, vehicles=[vehicle("c1", "car", 0.0, -1.75)])
    state = view.state()
    assert state["xr"] == "unavailable" and state["error"] is None
    camera = state["camera"]
    assert camera["position"] == list(EYE) and camera["heading"] == 0 and camera["lean"] == 0
    model = Camera(tuple(camera["position"]), camera["heading"], camera["lean"],
                   world["display"]["hfov_deg"], WIDTH, HEIGHT)
    image = view.page.screenshot(Path("/tmp/view-hmd-flat.png"))
    palette = state["palette"]
    # The eastbound lane ahead of the eye, 5 and 12 m on, between the eye and the car.
    for distance in (5.0, 12.0):
        projected = model.project((EYE[0] + distance, -1.75, 0.0))
        assert projected is not None
        c, r = round(projected[0]), round(projected[1])
        assert near(image[r - 2: r + 3, c - 2: c + 3], palette["road"]).all(), distance
    # The car's rear face, three quarters of the way up.
    projected = model.project((-CAR["length"] / 2, -1.75, 0.75 * CAR["height"]))
    assert projected is not None
    c, r = round(projected[0]), round(projected[1])
    assert near(image[r - 2: r + 3, c - 2: c + 3], RED_CAR).all()
    assert view.page.errors == []


def test_without_a_headset_each_drawn_frame_is_still_reported(
        start_view: Callable[[dict[str, Any]], View]) -> None:
    view = start_view(hmd_world())
    view.page.page.wait_for_function("window.bikesimView.state().xr === 'unavailable'")
    sent, drawn = view.send_until_drawn(5, eye=EYE, vehicles=[vehicle("c1", "car", 0.0, -1.75, speed=8.0)])
    assert len(drawn) >= 5
    for report in drawn:
        original = sent[report["seq"]]
        assert (report["tick"], report["mono_ns"]) == (original["tick"], original["mono_ns"])
        assert 0 < report["drawn_ns"] - report["mono_ns"] < 1_000_000_000
    assert view.page.errors == []


@pytest.mark.parametrize(("head_position", "yaw", "pitch"), [
    ((0.0, 0.0, 0.0), 0.0, 0.0),
    ((0.0, 0.0, 0.0), math.radians(30), 0.0),  # the head turned 30° to the left
    ((0.0, 0.0, 0.0), 0.0, math.radians(-20)),  # … and 20° down
    ((0.1, 0.05, -0.2), math.radians(-45), math.radians(10)),  # moved right, up and forward
], ids=["still", "turned-left", "looking-down", "moved-and-turned"])
def test_a_headsets_view_is_its_head_pose_about_the_riders_eye_and_heading(
        start_view: Callable[..., View], head_position: tuple[float, float, float], yaw: float,
        pitch: float) -> None:
    """The eye pose to the camera pose, as the page composes them while a headset presents
    (the session itself cannot run here, see the module's docstring). The head pose is in
    WebXR's local space: x right, y up, z back; turned ``yaw`` about its up (to the left
    when positive), then ``pitch`` about its right (up when positive). The expected pose
    follows from the definitions: the local space's forward lies along the heading."""
    view = start_view(hmd_world())
    eye, heading = [3.0, -1.75, 1.2], 0.7
    # The quaternion [x, y, z, w] of the yaw about y, then the pitch about the turned x.
    cy, sy, cp, sp = math.cos(yaw / 2), math.sin(yaw / 2), math.cos(pitch / 2), math.sin(pitch / 2)
    orientation = [cy * sp, sy * cp, -sy * sp, cy * cp]
    got = view.page.page.evaluate(
        "([eye, heading, position, orientation]) => "
        "window.bikesimView.headsetViewAt(eye, heading, position, orientation)",
        [eye, heading, list(head_position), orientation])
    forward_h = (math.cos(heading), math.sin(heading), 0.0)
    left_h = (-math.sin(heading), math.cos(heading), 0.0)
    up = (0.0, 0.0, 1.0)
    right_x, up_y, back_z = head_position
    position = [e - right_x * lh + up_y * u - back_z * fh
                for e, lh, u, fh in zip(eye, left_h, up, forward_h, strict=True)]
    direction = heading + yaw
    forward = [math.cos(pitch) * math.cos(direction), math.cos(pitch) * math.sin(direction),
               math.sin(pitch)]
    head_up = [-math.sin(pitch) * math.cos(direction), -math.sin(pitch) * math.sin(direction),
               math.cos(pitch)]
    assert got["position"] == pytest.approx(position, abs=1e-6)
    assert got["forward"] == pytest.approx(forward, abs=1e-6)
    assert got["up"] == pytest.approx(head_up, abs=1e-6)
    assert view.page.errors == []


LAB_HOST = "bikesim-rig.test"  # a name for the rig's address, as another PC on the lab network has


@pytest.fixture
def lab_browser(chromium: Browser) -> Iterator[Browser]:
    """Chromium that reaches the view server (on 127.0.0.1) by :data:`LAB_HOST`, as a PC on the
    lab network reaches the rig by its name: a page there is not a secure context."""
    browser = chromium.browser_type.launch(
        executable_path=str(chromium_path()), headless=True,
        args=[*CHROMIUM_ARGS, f"--host-resolver-rules=MAP {LAB_HOST} 127.0.0.1"])
    try:
        yield browser
    finally:
        browser.close()


def test_a_page_that_is_not_a_secure_context_says_to_open_it_at_the_loopback(
        tmp_path: Path, lab_browser: Browser) -> None:
    with running_server(tmp_path / "server.log") as server:
        server.send_loop_message(hmd_world())
        context = lab_browser.new_context(viewport=VIEWPORT, device_scale_factor=1)
        page = context.new_page()
        errors: list[str] = []
        page.on("pageerror", lambda error: errors.append(str(error)))
        page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
        page.goto(f"http://{LAB_HOST}:{server.http_port}/view")
        assert page.evaluate("[window.isSecureContext, typeof navigator.xr]") == [False, "undefined"]
        page.wait_for_function("window.bikesimView && window.bikesimView.state().xr === 'unavailable'")
        notice = page.locator("#xr-notice")
        assert notice.is_visible()
        text = notice.inner_text()
        assert text.startswith(NOTICE) and "secure context" in text
        assert "127.0.0.1 or localhost" in text
        assert errors == []
        context.close()


def test_other_presets_show_neither_the_line_nor_the_button(
        start_view: Callable[[dict[str, Any]], View]) -> None:
    view = start_view(street_world())
    view.show(eye=EYE)
    assert view.state()["xr"] is None
    page = view.page.page
    assert not page.locator("#xr-notice").is_visible()
    assert not page.locator("#enter-vr").is_visible()
    assert view.page.errors == []
