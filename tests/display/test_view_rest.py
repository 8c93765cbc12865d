"""The rest scene between trials in a real browser (Debian's Chromium) against the real view
server: an even mid-grey field with the protocol's message and a countdown, until the next
trial's world."""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from bikesim.display.protocol import rest_message
from tests.display.browser import VIEWPORT, chromium, open_page
from tests.display.scene_server import EYE_HEIGHT, View, near, start_view, street_world

__all__ = ["chromium", "open_page", "start_view"]  # the fixtures this module uses

WIDTH, HEIGHT = VIEWPORT["width"], VIEWPORT["height"]
EYE = (-20.0, -1.75, EYE_HEIGHT)
REST_GREY = (128, 128, 128)  # view.html's #rest background, #808080
TEXT = (32, 32, 32)  # its text colour, #202020


def _rest_shown(view: View) -> dict[str, Any]:
    view.page.page.wait_for_function("window.bikesimView.state().rest !== null")
    view.next_animation_frames()
    rest: dict[str, Any] = view.state()["rest"]
    return rest


def test_a_timed_rest_shows_the_message_and_counts_down_then_the_next_world_ends_it(
        start_view: Callable[[dict[str, Any]], View], tmp_path: Path) -> None:
    view = start_view(street_world())
    view.show(eye=EYE)
    street = view.page.screenshot()
    assert near(street, REST_GREY).mean() < 0.05  # the street is not the rest scene
    view.server.send_loop_message({"type": "end", "version": 1, "tick": 99, "outcome": "cleared"})
    view.server.send_loop_message(rest_message(3.0, "Have a rest"))
    rest = _rest_shown(view)
    assert rest["message"] == "Have a rest" and rest["count"] in {"3", "2"}
    image = view.page.screenshot(tmp_path / "rest.png")
    # Everything but the words is the even grey: no street, sky or vehicle shows through.
    grey = near(image, REST_GREY)
    assert grey.mean() > 0.9, grey.mean()
    assert grey[:HEIGHT // 4].all() and grey[-HEIGHT // 4:].all()
    words = near(image, TEXT)
    rows, columns = words.nonzero()
    assert words.sum() > 200  # the message and the count are drawn
    assert abs(columns.mean() - WIDTH / 2) < WIDTH * 0.1  # centred
    assert abs(rows.mean() - HEIGHT / 2) < HEIGHT * 0.2
    # The count goes down on the page's own clock, to 0.
    view.page.page.wait_for_function("window.bikesimView.state().rest.count === '1'", timeout=5000)
    view.page.page.wait_for_function("window.bikesimView.state().rest.count === '0'", timeout=5000)
    # The next trial's world ends it.
    view.server.send_loop_message(street_world())
    view.page.page.wait_for_function("window.bikesimView.state().rest === null")
    view.show(eye=EYE)
    assert near(view.page.screenshot(), REST_GREY).mean() < 0.05


def test_a_rest_until_go_says_please_wait_without_a_count(
        start_view: Callable[[dict[str, Any]], View]) -> None:
    view = start_view(street_world())
    view.server.send_loop_message(rest_message(None, None))
    rest = _rest_shown(view)
    assert rest == {"message": "Please wait", "count": ""}
    time.sleep(1.2)
    assert view.state()["rest"] == {"message": "Please wait", "count": ""}  # nothing counts


def test_a_page_that_joins_during_a_rest_shows_it(
        start_view: Callable[..., View], open_page: Callable[..., Any]) -> None:
    view = start_view(street_world())
    view.server.send_loop_message({"type": "end", "version": 1, "tick": 99, "outcome": "cleared"})
    view.server.send_loop_message(rest_message(30.0, None))
    _rest_shown(view)
    late = open_page(f"{view.server.base_url}/view?screen=centre")
    late.page.wait_for_function("window.bikesimView && window.bikesimView.state().rest !== null")
    assert late.evaluate("window.bikesimView.state().rest.message") == "Rest"
