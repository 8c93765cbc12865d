"""The view's sound in a real browser: one positioned source (a THREE.PositionalAudio on a
Web Audio context) per vehicle in view whose type sounds, as the page's own state counts
them; none for a vehicle out of view, of a silent type, or gone from the stream."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import pytest

from tests.display.browser import chromium, open_page
from tests.display.scene_server import (
    EYE_HEIGHT,
    View,
    start_view,
    street_world,
    vehicle,
)

__all__ = ["chromium", "open_page", "start_view"]  # the fixtures this module uses

EYE = (-20.0, -1.75, EYE_HEIGHT)  # looking east along the street
AHEAD = [vehicle("c1", "car", 0.0, -1.75, speed=11.0), vehicle("v1", "van", 20.0, 1.75, speed=9.0)]
BEHIND = vehicle("c2", "car", -40.0, -1.75, speed=11.0)
SPEED_OF_SOUND = 343.0  # m/s in air at 20 °C


def _audio(view: View) -> dict[str, Any]:
    view.next_animation_frames()
    audio: dict[str, Any] = view.state()["audio"]
    return audio


def test_each_vehicle_in_view_gets_one_positioned_source_and_none_behind(
        start_view: Callable[..., View]) -> None:
    view = start_view(street_world(sound={"car": True, "van": True}))
    view.show(eye=EYE, vehicles=[*AHEAD, BEHIND])
    audio = _audio(view)
    assert view.state()["vehicles"] == 3
    assert audio == {"sources": 2, "context": "running"}
    # The nearer car leaves the stream: its source goes with it.
    view.show(eye=EYE, vehicles=[AHEAD[1], BEHIND])
    assert _audio(view)["sources"] == 1
    # Turning round puts the one behind in view and the van out of it.
    view.show(eye=EYE, heading=math.pi, vehicles=[AHEAD[1], BEHIND])
    assert _audio(view)["sources"] == 1
    assert [s["id"] for s in view.page.evaluate("window.bikesimView.soundingVehicles()")] == ["c2"]
    assert view.page.page.locator("#sound-notice").is_hidden()  # the context runs
    assert view.page.errors == []


def test_sound_off_for_every_type_makes_no_source(start_view: Callable[..., View]) -> None:
    view = start_view(street_world(sound={"car": False, "van": False}))
    view.show(eye=EYE, vehicles=[*AHEAD, BEHIND])
    assert view.state()["vehicles"] == 3
    assert _audio(view)["sources"] == 0


def test_sound_per_type_sounds_only_the_types_switched_on(start_view: Callable[..., View]) -> None:
    view = start_view(street_world(sound={"car": False, "van": True}))
    view.show(eye=EYE, vehicles=[*AHEAD, BEHIND])
    audio = _audio(view)
    assert audio["sources"] == 1
    sounding = view.page.evaluate("window.bikesimView.soundingVehicles()")
    assert [s["id"] for s in sounding] == ["v1"]


def test_an_approaching_engine_sounds_higher_than_a_receding_one_by_dopplers_ratio(
        start_view: Callable[..., View]) -> None:
    """Two cars at the same speed, one driving towards the eye and one away: a source
    closing at v is heard at f·c / (c − v) and one leaving at f·c / (c + v), so the pitches'
    ratio is (c + v) / (c − v), c the speed of sound."""
    view = start_view(street_world(sound={"car": True}))
    speed = 15.0
    view.show(eye=EYE, vehicles=[vehicle("towards", "car", 10.0, -1.75, heading=math.pi, speed=speed),
                                 vehicle("away", "car", 10.0, 1.75, heading=0.0, speed=speed)])
    view.page.evaluate("window.bikesimView.pause()")
    view.next_animation_frames()
    sounding = {s["id"]: s for s in view.page.evaluate("window.bikesimView.soundingVehicles()")}
    towards, away = sounding["towards"], sounding["away"]
    # The speed along the line from the eye to each car where it was drawn (carried forward
    # along the street from where the frame put it).
    drawn = {vid: (x, y) for vid, x, y, _z, _heading in view.state()["drawn_vehicles"]}
    closing = speed * (drawn["towards"][0] - EYE[0]) / math.dist(drawn["towards"], EYE[:2])
    leaving = speed * (drawn["away"][0] - EYE[0]) / math.dist(drawn["away"], EYE[:2])
    expected = (SPEED_OF_SOUND / (SPEED_OF_SOUND - closing)) / (SPEED_OF_SOUND / (SPEED_OF_SOUND + leaving))
    assert towards["engine_hz"] / away["engine_hz"] == pytest.approx(expected, rel=1e-9)
    assert towards["doppler"] > 1 > away["doppler"]
    assert towards["distance_model"] == "inverse" and towards["ref_distance"] > 0
    assert towards["rolloff"] > 0


def test_while_the_browser_holds_the_sound_back_a_notice_asks_for_a_click_that_starts_it(
        start_view: Callable[..., View]) -> None:
    """A desktop browser starts a page's audio only after a click or a key on it. Headless
    Chromium lets it start by itself whatever the policy, so the test suspends the page's
    context, as such a browser holds it, through three.js's shared AudioContext."""
    view = start_view(street_world(sound={"car": True}))
    view.show(eye=EYE, vehicles=AHEAD[:1])
    assert _audio(view) == {"sources": 1, "context": "running"}
    notice = view.page.page.locator("#sound-notice")
    assert notice.is_hidden()
    view.page.evaluate("import('three').then((THREE) => THREE.AudioContext.getContext().suspend())")
    assert _audio(view) == {"sources": 1, "context": "suspended"}
    assert notice.is_visible() and notice.inner_text() == "click for sound"
    view.page.page.mouse.click(10, 10)
    view.page.page.wait_for_function("window.bikesimView.state().audio.context === 'running'")
    view.next_animation_frames()
    assert notice.is_hidden()
    view.page.evaluate("import('three').then((THREE) => THREE.AudioContext.getContext().suspend())")
    view.page.page.keyboard.press("Space")
    view.page.page.wait_for_function("window.bikesimView.state().audio.context === 'running'")
    assert view.page.errors == []
