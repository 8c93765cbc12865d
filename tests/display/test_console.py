"""The operator's console at ``/console``, in headless Chromium against the real view server
process as the loop starts it (:class:`bikesim.display.link.ViewServer`): each control reaches
the loop's side, one console drives and the others watch, a token guards a server bound beyond
loopback, and the trial is drawn from above where its frames put it."""

from __future__ import annotations

import datetime
import http.client
import math
import time
import urllib.parse
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
import orjson
import pytest
from PIL import Image
from playwright.sync_api import ViewportSize
from websockets.exceptions import InvalidStatus
from websockets.sync.client import connect

from bikesim.display.link import ViewServer
from bikesim.display.protocol import OPERATOR_COMMANDS, Message, encode
from bikesim.session.console import apply_operator_command, forward_operator_commands
from tests.display.browser import BrowserPage, chromium, open_page
from tests.display.scene_server import BLUE_VAN, RED_CAR, frame, near, street_world, vehicle

__all__ = ["chromium", "open_page"]  # the fixtures

CONSOLE_VIEWPORT: ViewportSize = {"width": 1280, "height": 720}
BUTTONS = ("go", "pause_after_trial", "resume", "abort_trial", "end_session")
KEYS = {"go": "g", "pause_after_trial": "p", "resume": "r", "abort_trial": "a",
        "end_session": "e"}
RIDER_ORANGE = (255, 140, 0)
LANE_GREY = (0x58, 0x58, 0x5C)
EYE = (-0.3, -5.5, 1.65)


class RecordingControl:
    """A session control that only remembers what it was asked, in order."""

    def __init__(self) -> None:
        self.calls: list[tuple[str, ...]] = []

    def go(self, at: float | None = None) -> None:
        self.calls.append(("go",))

    def pause_after_trial(self) -> None:
        self.calls.append(("pause_after_trial",))

    def resume(self) -> None:
        self.calls.append(("resume",))

    def abort_trial(self) -> None:
        self.calls.append(("abort_trial",))

    def end_session(self) -> None:
        self.calls.append(("end_session",))

    def note(self, text: str) -> None:
        self.calls.append(("note", text))


@contextmanager
def console_server(address: str = "127.0.0.1:0") -> Iterator[ViewServer]:
    with ViewServer(address, "--console") as view:
        yield view


def local_url(view: ViewServer, which: str = "console") -> str:
    """The server's console (or view) URL with the host this machine reaches it at."""
    url = urllib.parse.urlsplit(view.console_url if which == "console" else view.url)
    return url._replace(netloc=f"127.0.0.1:{url.port}").geturl()


def operator_messages(view: ViewServer, count: int, timeout: float = 10.0) -> list[Message]:
    """The next ``count`` operator messages that ``view.feedback()`` yields."""
    found: list[Message] = []
    deadline = time.monotonic() + timeout
    while len(found) < count and time.monotonic() < deadline:
        found += [m for m in view.feedback() if m["type"] == "operator"]
        time.sleep(0.01)
    return found


def open_console(open_page: Callable[..., BrowserPage], url: str, role: str) -> BrowserPage:
    page = open_page(url, CONSOLE_VIEWPORT)
    page.page.wait_for_function(f"window.bikesimConsole && "
                                f"window.bikesimConsole.state().role === '{role}'")
    return page


def click(page: BrowserPage, command: str) -> None:
    """Press the console's button for ``command``."""
    page.page.click(f'button[data-command="{command}"]')


def test_each_button_and_each_key_sends_its_command_to_the_loop(
        open_page: Callable[..., BrowserPage]) -> None:
    with console_server() as view:
        page = open_console(open_page, view.console_url, "driver")
        for command in BUTTONS:
            click(page, command)
            (message,) = operator_messages(view, 1)
            assert message["command"] == command
        for command, key in KEYS.items():
            page.page.keyboard.press(key)
            (message,) = operator_messages(view, 1)
            assert message["command"] == command
        assert operator_messages(view, 1, timeout=0.3) == []  # one message per press, no more
        assert page.errors == []


def test_a_note_arrives_with_its_text_and_its_time(open_page: Callable[..., BrowserPage]) -> None:
    with console_server() as view:
        page = open_console(open_page, view.console_url, "driver")
        page.page.keyboard.press("n")  # the key that opens the note
        text = "P01 asked for a break; shoe lace retied"
        page.page.keyboard.type(text)
        before_ns, before = time.monotonic_ns(), datetime.datetime.now(datetime.UTC)
        page.page.keyboard.press("Enter")
        (message,) = operator_messages(view, 1)
        after_ns, after = time.monotonic_ns(), datetime.datetime.now(datetime.UTC)
        assert message["command"] == "note" and message["text"] == text
        # The server and the loop share the monotonic clock; the wall time is UTC, to the ms.
        assert before_ns <= message["mono_ns"] <= after_ns
        stamped = datetime.datetime.fromisoformat(message["time"])
        assert stamped.utcoffset() == datetime.timedelta(0)
        assert before - datetime.timedelta(milliseconds=1) <= stamped <= after
        # The console lists what it sent, and an empty note is not sent.
        page.page.wait_for_function("window.bikesimConsole.state().sent.length === 1")
        click(page, "note")
        assert operator_messages(view, 1, timeout=0.5) == []
        assert page.errors == []


def test_the_commands_reach_a_session_control_through_the_one_wiring_call(
        open_page: Callable[..., BrowserPage]) -> None:
    control = RecordingControl()
    with console_server() as view:
        forward_operator_commands(view, control)
        page = open_console(open_page, view.console_url, "driver")
        for sent, command in enumerate(BUTTONS, start=1):
            click(page, command)
            page.page.wait_for_function(
                "n => window.bikesimConsole.state().sent.length === n", arg=sent)
            view.poll()
        page.page.fill("#note-text", "calm")
        click(page, "note")
        deadline = time.monotonic() + 10
        while len(control.calls) < len(OPERATOR_COMMANDS) and time.monotonic() < deadline:
            view.poll()
            time.sleep(0.01)
    assert control.calls == [*((c,) for c in BUTTONS), ("note", "calm")]


def test_apply_operator_command_calls_only_for_an_operator_message() -> None:
    control = RecordingControl()
    assert not apply_operator_command({"type": "drawn", "command": "go"}, control)
    assert not apply_operator_command({"type": "operator", "command": "explode"}, control)
    assert not apply_operator_command({"type": "operator", "command": "note"}, control)
    assert apply_operator_command({"type": "operator", "command": "abort_trial"}, control)
    assert apply_operator_command({"type": "operator", "command": "note", "text": "x"}, control)
    assert control.calls == [("abort_trial",), ("note", "x")]


def test_a_second_console_watches_and_cannot_drive_until_the_first_leaves(
        open_page: Callable[..., BrowserPage]) -> None:
    with console_server() as view:
        driver = open_console(open_page, view.console_url, "driver")
        watcher = open_console(open_page, view.console_url, "watcher")
        disabled = watcher.evaluate(
            "[...document.querySelectorAll('button[data-command]')].map(b => b.disabled)")
        assert disabled and all(disabled)
        assert not any(driver.evaluate(
            "[...document.querySelectorAll('button[data-command]')].map(b => b.disabled)"))
        # Its keys do nothing, and a command it sends anyway is refused by the server.
        watcher.page.keyboard.press("a")
        watcher.evaluate("window.bikesimConsole.send('end_session')")
        watcher.page.wait_for_function("window.bikesimConsole.state().refused.length === 1")
        assert watcher.evaluate("window.bikesimConsole.state().refused[0].code") == "watcher"
        click(driver, "resume")
        (message,) = operator_messages(view, 1)
        assert message["command"] == "resume"  # the watcher's never reached the loop
        # The driver leaves: the watcher drives now.
        driver.page.close()
        watcher.page.wait_for_function("window.bikesimConsole.state().role === 'driver'")
        click(watcher, "go")
        assert [m["command"] for m in operator_messages(view, 1)] == ["go"]
        assert watcher.errors == []


def status_code(port: int, path: str) -> int:
    connection = http.client.HTTPConnection("127.0.0.1", port, timeout=5)
    connection.request("GET", path)
    status = connection.getresponse().status
    connection.close()
    return status


def websocket_status(port: int, path: str) -> int:
    """101 when the handshake is accepted, else the status the server refused it with."""
    try:
        with connect(f"ws://127.0.0.1:{port}{path}", open_timeout=5):
            return 101
    except InvalidStatus as refused:
        return refused.response.status_code


def test_loopback_needs_no_token() -> None:
    with console_server() as view:
        assert view.token is None and "token" not in view.console_url
        port = urllib.parse.urlsplit(view.console_url).port
        assert port is not None
        assert status_code(port, "/console") == 200
        assert websocket_status(port, "/operator") == 101


def test_bound_beyond_loopback_every_request_needs_the_token(
        open_page: Callable[..., BrowserPage]) -> None:
    with console_server("0.0.0.0:0") as view:
        token = view.token
        assert token is not None and f"?token={token}" in view.console_url
        assert f"?token={token}" in view.url
        port = urllib.parse.urlsplit(view.console_url).port
        assert port is not None
        for path in ("/console", "/view", "/static/console.js", "/static/view.js"):
            assert status_code(port, path) == 401, path
            assert status_code(port, f"{path}?token=wrong{token}") == 401, path
            assert status_code(port, f"{path}?token={token}") == 200, path
        for path in ("/operator", "/scene"):
            assert websocket_status(port, path) == 401, path
            assert websocket_status(port, f"{path}?token={token}") == 101, path
        # A browser with the printed URL gets the page, its files and its socket.
        page = open_console(open_page, local_url(view), "driver")
        click(page, "go")
        assert [m["command"] for m in operator_messages(view, 1)] == ["go"]
        assert page.errors == []
        # The participant's view too: its page, its three.js modules and its /scene socket.
        view.send_control(street_world())
        participant = open_page(local_url(view, "view"))
        participant.page.wait_for_function(
            "window.bikesimView && window.bikesimView.state().world_received")
        assert participant.errors == []
        # Without it, the browser is refused too.
        refused = open_page(local_url(view).split("?")[0], CONSOLE_VIEWPORT)
        assert "token is required" in refused.page.content()


def canvas_pixel(page: BrowserPage, world: dict[str, Any], x: float, y: float
                 ) -> tuple[int, int]:
    """Where the console draws the world point (x, y) [m], by its definition
    (docs/scene-protocol.md, "Console"): north up, the middle of the crossing at the canvas's
    centre, ``view_span_m`` across its width."""
    rect = page.evaluate("(r => [r.left, r.top, r.width, r.height])"
                         "(document.getElementById('top-down').getBoundingClientRect())")
    left, top, width, height = rect
    span = page.evaluate("window.bikesimConsole.state().view_span_m")
    crossing = world["crossing"]
    half = crossing["length"] / 2
    cx = crossing["start"][0] + half * math.cos(crossing["heading"])
    cy = crossing["start"][1] + half * math.sin(crossing["heading"])
    scale = width / span
    return (round(left + width / 2 + (x - cx) * scale),
            round(top + height / 2 - (y - cy) * scale))


def patch(image: np.ndarray[Any, Any], pixel: tuple[int, int], radius: int = 2
          ) -> np.ndarray[Any, Any]:
    px, py = pixel
    return image[py - radius:py + radius + 1, px - radius:px + radius + 1]


def show(view: ViewServer, page: BrowserPage, seq: int, **pose: Any) -> dict[str, Any]:
    sent = frame(seq, eye=EYE, heading=math.pi / 2, **pose)
    view.send_frame(encode(sent))
    page.page.wait_for_function(f"window.bikesimConsole.state().frame_seq === {seq}")
    page.evaluate("new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))")
    return sent


def test_the_console_draws_the_trial_from_above_where_the_frames_put_it(
        open_page: Callable[..., BrowserPage], tmp_path: Path) -> None:
    world = street_world()
    car, van = (-15.0, -1.75), (12.0, 1.75)
    with console_server() as view:
        view.send_control(world)
        page = open_console(open_page, view.console_url, "driver")
        page.page.wait_for_function("window.bikesimConsole.state().world_received")
        page.evaluate("new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))")
        before = page.screenshot()
        car_px, van_px = canvas_pixel(page, world, *car), canvas_pixel(page, world, *van)
        # The street without its traffic: lane grey where the vehicles will be.
        assert near(patch(before, car_px), LANE_GREY).all()
        assert near(patch(before, van_px), LANE_GREY).all()

        shown = show(view, page, 0, vehicles=[vehicle("c1", "car", *car),
                                              vehicle("v1", "van", *van, heading=math.pi)],
                     phase="waiting")
        first = page.screenshot(tmp_path / "console.png")
        assert near(patch(first, car_px), RED_CAR).all()
        assert near(patch(first, van_px), BLUE_VAN).all()
        rider = shown["rider"]  # its front; the box is centred half its 1.8 m length behind
        rider_px = canvas_pixel(page, world, rider[0], rider[1] - 0.9)
        assert near(patch(first, rider_px, 1), RIDER_ORANGE).all()
        # The car's ends: 4.5 m long along x, so red 2 m either side, lane grey 3 m away.
        for dx, colour in ((-2.0, RED_CAR), (2.0, RED_CAR), (-3.0, LANE_GREY), (3.0, LANE_GREY)):
            assert near(patch(first, canvas_pixel(page, world, car[0] + dx, car[1]), 1),
                        colour).all(), dx

        moved = (20.0, -1.75)
        show(view, page, 1, vehicles=[vehicle("c1", "car", *moved)], phase="moving")
        second = page.screenshot()
        assert near(patch(second, canvas_pixel(page, world, *moved)), RED_CAR).all()
        assert near(patch(second, car_px), LANE_GREY).all()
        assert near(patch(second, van_px), LANE_GREY).all()  # the van has gone
        assert page.errors == []
    assert Image.open(tmp_path / "console.png").size == (CONSOLE_VIEWPORT["width"],
                                                        CONSOLE_VIEWPORT["height"])


def test_the_session_and_status_messages_are_shown(open_page: Callable[..., BrowserPage]) -> None:
    session = {"type": "session", "version": 1, "experiment": "street", "participant": "P07",
               "session": 1, "current": 2, "trials": [
                   {"trial": 1, "block": "practice", "block_kind": "practice", "block_trial": 1,
                    "repetition": 1, "factors": {}, "lanes": {"near": {"lag": 2.0, "gaps": [4.0]}},
                    "state": "done", "outcome": "cleared"},
                   {"trial": 2, "block": "main", "block_kind": "test", "block_trial": 1,
                    "repetition": 2, "factors": {"gap": "short"},
                    "lanes": {"near": {"lag": 2.0, "gaps": [4.0, 3.5], "speed": 11.2}},
                    "state": "running", "outcome": None}]}
    with console_server() as view:
        page = open_console(open_page, view.console_url, "driver")
        view.send_control(session)
        page.page.wait_for_function("window.bikesimConsole.state().session !== null")
        from bikesim.display.protocol import status_message

        assert view.send_status(status_message(
            trial=2, tick=1500, t=1.5, phase="waiting", speed=0.0,
            gaps=[{"lane": "near", "opens": 0.0, "length": 2.0},
                  {"lane": "near", "opens": 3.0, "length": 3.0}],
            timing={"ticks": 1500, "overruns": 3, "lateness_us": 42.0},
            rig_link=None, view_link={"frames_sent": 90, "frames_dropped": 1,
                                      "frames_drawn": 88, "latency_ms": 21.5}))
        page.page.wait_for_function("window.bikesimConsole.state().status !== null")
        body = page.page.inner_text("body")
        assert "P07 · street" in body
        assert "1 of 2 trials done" in body
        assert "gap=short" in body and "cleared" in body
        assert "near: lag 2.0 s, gaps 4.0 3.5 s, 11.2 m/s" in body
        assert "near: 2.0 s open, 0.5 s left" in body
        assert "near: 3.0 s in 1.5 s" in body
        assert "1500 ticks, 3 overruns, late 42 µs" in body
        assert "90 frames sent, 1 dropped, 88 drawn, latency 21.5 ms" in body
        assert page.evaluate("document.querySelector('tr.running').dataset.trial") == "2"
        assert page.errors == []


@pytest.mark.parametrize(("message", "refusals"), [
    (b"not json", []),
    (orjson.dumps({"type": "operator"}), ["command"]),
    (orjson.dumps({"type": "operator", "command": "shutdown"}), ["command"]),
    (orjson.dumps({"type": "operator", "command": "note", "text": "  "}), ["note"]),
    (orjson.dumps({"type": "operator", "command": "note", "text": "x" * 2001}), ["note"]),
])
def test_what_a_console_may_not_send_never_reaches_the_loop(message: bytes,
                                                            refusals: list[str]) -> None:
    with console_server() as view:
        port = urllib.parse.urlsplit(view.console_url).port
        with connect(f"ws://127.0.0.1:{port}/operator") as client:
            assert orjson.loads(client.recv(timeout=5))["role"] == "driver"
            client.send(message.decode())
            client.send(orjson.dumps({"type": "operator", "command": "resume"}).decode())
            answers: list[Message] = []
            while not answers or answers[-1]["type"] != "operator_sent":
                answers.append(orjson.loads(client.recv(timeout=5)))
        assert [a["code"] for a in answers[:-1]] == refusals
        assert [m["command"] for m in operator_messages(view, 1)] == ["resume"]
