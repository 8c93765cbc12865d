"""The real view server in a process of its own, as the loop starts it, with a small street
to show: the parent binds the listening socket and passes it down, feeds world and end
messages on stdin and frames by UDP, and reads the server's reports from the same UDP socket."""

from __future__ import annotations

import math
import select
import socket
import subprocess
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
import orjson
import pytest
from numpy.typing import NDArray
from playwright.sync_api import ViewportSize

from bikesim.display.settings import SCREEN_PRESETS
from tests.display.browser import VIEWPORT, BrowserPage

LANE_WIDTH = 3.5  # m
STREET_HALF_LENGTH = 200.0  # m, along x on either side of the crossing
KERB_HEIGHT = 0.12  # m
PAVEMENT_WIDTH = 2.5  # m
RED_CAR = (200, 30, 30)
BLUE_VAN = (30, 60, 200)
VEHICLE_TYPES: dict[str, dict[str, Any]] = {
    "car": {"length": 4.5, "width": 1.8, "height": 1.5, "colour": list(RED_CAR)},
    "van": {"length": 5.5, "width": 2.0, "height": 2.2, "colour": list(BLUE_VAN)},
}
EYE_HEIGHT = 1.65  # m


def _border(y: float, reverse: bool) -> list[list[float]]:
    xs = (STREET_HALF_LENGTH, -STREET_HALF_LENGTH) if reverse else (-STREET_HALF_LENGTH, STREET_HALF_LENGTH)
    return [[xs[0], y], [0.0, y], [xs[1], y]]


def hank_screens() -> list[dict[str, Any]]:
    """The ``hank`` preset's screens as the world message lists them."""
    return [{"name": name, "corners": {"bl": list(bl), "br": list(br), "tl": list(tl)}}
            for name, (bl, br, tl) in SCREEN_PRESETS["hank"].items()]


def street_world(*, kerbs: bool = True, seed: int = 7, hfov_deg: float = 90.0,
                 **display: Any) -> dict[str, Any]:
    """A two-way street along x: an eastbound lane at y < 0 and a westbound one at y > 0,
    each 3.5 m wide, with a dashed centre line, kerbs and pavements, and the rider's crossing
    northwards at x = 0. ``display`` adds to (or replaces) the world's display section."""
    half = LANE_WIDTH / 2
    lanes = [
        {"id": "east_0", "edge": "east", "index": 0, "width": LANE_WIDTH,
         "centreline": _border(-half, False), "left": _border(0.0, False),
         "right": _border(-LANE_WIDTH, False)},
        {"id": "west_0", "edge": "west", "index": 0, "width": LANE_WIDTH,
         "centreline": _border(half, True), "left": _border(0.0, True),
         "right": _border(LANE_WIDTH, True)},
    ]
    dashes = []
    x = -STREET_HALF_LENGTH
    while x < STREET_HALF_LENGTH:
        dashes += [[x, 0.0], [x + 3.0, 0.0]]
        x += 9.0
    markings = [
        {"style": "dashed", "points": dashes, "width": 0.12},
        {"style": "solid", "points": _border(-LANE_WIDTH + 0.25, False), "width": 0.12},
        {"style": "solid", "points": _border(LANE_WIDTH - 0.25, True), "width": 0.12},
    ]
    return {
        "type": "world", "version": 1,
        "trial": {"experiment": "street", "participant": "P01", "index": 0},
        "lanes": lanes,
        "markings": markings,
        "kerbs": ([{"points": _border(-LANE_WIDTH, False), "height": KERB_HEIGHT},
                   {"points": _border(LANE_WIDTH, True), "height": KERB_HEIGHT}] if kerbs else []),
        "pavement_width": PAVEMENT_WIDTH,
        "crossing": {"start": [0.0, -LANE_WIDTH], "heading": math.pi / 2,
                     "length": 2 * LANE_WIDTH + 2.0, "width": 2.0},
        "conflict_points": [{"lane": "east_0", "point": [0.0, -half]},
                            {"lane": "west_0", "point": [0.0, half]}],
        "vehicle_types": VEHICLE_TYPES,
        "roadside_seed": seed,
        "rider": {"vehicle": "bicycle", "length": 1.8, "width": 0.6, "eye_height": EYE_HEIGHT,
                  "eye_back": 0.3},
        "display": {"preset": "single", "rate_hz": 62.5, "hfov_deg": hfov_deg, "near": 0.1,
                    "far": 500.0, **display},
    }


def vehicle(vid: str, vtype: str, x: float, y: float, heading: float = 0.0,
            speed: float = 0.0) -> list[Any]:
    size = VEHICLE_TYPES[vtype]
    return [vid, vtype, x, y, 0.0, heading, speed, size["length"], size["width"]]


def frame(seq: int, *, eye: Sequence[float], heading: float = 0.0, lean: float = 0.0,
          vehicles: Sequence[list[Any]] = (), phase: str = "waiting",
          dt: float = 0.016, patch: int = 0) -> dict[str, Any]:
    """A frame with the rider's eye at ``eye`` looking along ``heading`` [rad]."""
    x, y, _ = eye
    return {"type": "frame", "version": 1, "seq": seq, "tick": 16 * seq, "t": seq * dt,
            "mono_ns": time.monotonic_ns(), "phase": phase, "patch": patch,
            "rider": [x, y, 0.0, heading, lean, 0.0], "eye": list(eye),
            "vehicles": list(vehicles)}


class SceneServer:
    """A running ``python -m bikesim.display.server`` and the loop's side of its sockets."""

    def __init__(self, process: subprocess.Popen[bytes], ready: dict[str, Any]) -> None:
        self.process = process
        self.http_port: int = ready["http_port"]
        self.udp_port: int = ready["udp_port"]
        self.loop_socket = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.loop_socket.bind(("127.0.0.1", 0))
        self.loop_socket.connect(("127.0.0.1", self.udp_port))

    @property
    def base_url(self) -> str:
        return f"http://127.0.0.1:{self.http_port}"

    @property
    def scene_url(self) -> str:
        return f"ws://127.0.0.1:{self.http_port}/scene"

    def send_loop_message(self, message: dict[str, Any]) -> None:
        """A world or end message, as the loop writes it to the server's stdin."""
        assert self.process.stdin is not None
        self.process.stdin.write(orjson.dumps(message) + b"\n")
        self.process.stdin.flush()

    def send_frame(self, message: dict[str, Any]) -> None:
        self.loop_socket.send(orjson.dumps(message))

    def reports(self, kind: str, timeout: float, *, until: int = 1) -> list[dict[str, Any]]:
        """The server's UDP reports of ``type`` kind, until ``until`` came or the timeout."""
        found: list[dict[str, Any]] = []
        deadline = time.monotonic() + timeout
        while len(found) < until and (left := deadline - time.monotonic()) > 0:
            if not select.select([self.loop_socket], [], [], left)[0]:
                break
            message = orjson.loads(self.loop_socket.recv(65_536))
            if message["type"] == kind:
                found.append(message)
        return found

    def close_stdin(self) -> None:
        assert self.process.stdin is not None
        self.process.stdin.close()


@contextmanager
def running_server(log: Path) -> Iterator[SceneServer]:
    """Start the server on a socket bound here, as the loop does; kill it at the end."""
    listening = socket.create_server(("127.0.0.1", 0))
    with log.open("wb") as stderr:
        process = subprocess.Popen(
            [sys.executable, "-m", "bikesim.display.server", "--http-fd", str(listening.fileno())],
            pass_fds=(listening.fileno(),), stdin=subprocess.PIPE, stdout=subprocess.PIPE,
            stderr=stderr)
    listening.close()
    server = None
    try:
        assert process.stdout is not None
        if not select.select([process.stdout], [], [], 20)[0]:
            raise AssertionError(f"the server printed no ready line: {log.read_text()}")
        ready = orjson.loads(process.stdout.readline())
        assert ready["type"] == "ready", ready
        server = SceneServer(process, ready)
        yield server
    finally:
        if process.poll() is None:
            process.kill()
        process.wait(timeout=10)
        if server is not None:
            server.loop_socket.close()
        for pipe in (process.stdin, process.stdout):
            if pipe is not None:
                pipe.close()


class View:
    """The page and the server it draws from, with the frames sent so far."""

    def __init__(self, server: SceneServer, page: BrowserPage) -> None:
        self.server = server
        self.page = page
        self.seq = 0

    def state(self) -> dict[str, Any]:
        state: dict[str, Any] = self.page.evaluate("window.bikesimView.state()")
        return state

    def send(self, **pose: Any) -> dict[str, Any]:
        sent = frame(self.seq, **pose)
        self.server.send_frame(sent)
        self.seq += 1
        return sent

    def send_until_drawn(self, count: int, timeout: float = 30.0, **pose: Any
                         ) -> tuple[dict[int, dict[str, Any]], list[dict[str, Any]]]:
        """Send the pose every 30 ms until the page has reported ``count`` frames drawn, however
        slowly it draws (or the timeout [s]): the frames sent by seq, and the reports."""
        sent: dict[int, dict[str, Any]] = {}
        drawn: list[dict[str, Any]] = []
        deadline = time.monotonic() + timeout
        while len(drawn) < count and time.monotonic() < deadline:
            message = self.send(**pose)
            sent[message["seq"]] = message
            drawn += self.server.reports("drawn", 0.03, until=count - len(drawn))
        return sent, drawn

    def show(self, **pose: Any) -> None:
        """Send the pose twice (so it is standing still: nothing to extrapolate) and wait until
        the page has drawn it."""
        self.send(**pose)
        last = self.send(**pose)["seq"]
        self.page.page.wait_for_function(f"window.bikesimView.state().drawn_seq === {last}")
        self.next_animation_frames()

    def next_animation_frames(self) -> None:
        self.page.evaluate("new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))")


COLOUR_TOLERANCE = 3  # per 8-bit channel


def near(image: NDArray[np.uint8], colour: tuple[int, int, int] | list[int]) -> NDArray[np.bool_]:
    difference = np.abs(image.astype(int) - np.array(colour, dtype=int))
    result: NDArray[np.bool_] = (difference <= COLOUR_TOLERANCE).all(axis=-1)
    return result


@pytest.fixture
def start_view(tmp_path: Path, open_page: Callable[..., BrowserPage]
               ) -> Iterator[Callable[..., View]]:
    """A server with a trial under way, and pages that join it: ``start(world, screen,
    viewport)`` sends ``world`` to the server (None: the world it has) and opens
    ``/view?screen=SCREEN`` in a page of ``viewport``'s size."""
    with running_server(tmp_path / "server.log") as server:
        def start(world: dict[str, Any] | None, screen: str = "centre",
                  viewport: ViewportSize = VIEWPORT) -> View:
            if world is not None:
                server.send_loop_message(world)
            page = open_page(f"{server.base_url}/view?screen={screen}", viewport)
            page.page.wait_for_function(
                "window.bikesimView && window.bikesimView.state().world_received")
            return View(server, page)

        yield start
