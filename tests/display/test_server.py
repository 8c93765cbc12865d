"""The view server as the loop runs it: a process on a socket its parent bound, fed the world on
stdin and frames by UDP, relaying them to renderers by the scene protocol (docs/scene-protocol.md)
without ever waiting for a slow one, and reporting back to the loop by UDP."""

from __future__ import annotations

import http.client
import importlib.resources
import socket
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import orjson
import pytest
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import ClientConnection, connect

from bikesim.display.protocol import replay_message
from tests.display.scene_server import SceneServer, frame, running_server, street_world, vehicle

SUBSCRIBE = {"type": "subscribe", "protocol": "bikesim.scene", "version": 1, "screen": "centre"}
EYE = (-20.0, -1.75, 1.65)
STATIC = importlib.resources.files("bikesim.display") / "static"


@pytest.fixture
def server(tmp_path: Path) -> Iterator[SceneServer]:
    with running_server(tmp_path / "server.log") as running:
        yield running


def receive(client: ClientConnection, timeout: float = 5.0) -> dict[str, Any]:
    message: dict[str, Any] = orjson.loads(client.recv(timeout=timeout))
    return message


@contextmanager
def subscribe(server: SceneServer, screen: str = "centre", **kwargs: Any
              ) -> Iterator[ClientConnection]:
    with connect(server.scene_url, **kwargs) as client:
        client.send(orjson.dumps({**SUBSCRIBE, "screen": screen}).decode())
        assert receive(client) == {"type": "hello", "protocol": "bikesim.scene", "version": 1,
                                   "clock": "monotonic_ns"}
        yield client


def get(server: SceneServer, path: str) -> tuple[http.client.HTTPResponse, bytes]:
    connection = http.client.HTTPConnection("127.0.0.1", server.http_port, timeout=5)
    connection.request("GET", path)
    response = connection.getresponse()
    body = response.read()
    connection.close()
    return response, body


def test_the_ready_line_names_both_ports_and_the_socket_is_the_one_passed_down(
        server: SceneServer) -> None:
    assert server.http_port > 0 and server.udp_port > 0
    response, _ = get(server, "/view")
    assert response.status == 200


def test_a_renderer_gets_hello_the_world_and_the_frames(server: SceneServer) -> None:
    world = street_world()
    server.send_loop_message(world)
    with subscribe(server, subprotocols=["bikesim.scene.v1"]) as client:
        assert client.subprotocol == "bikesim.scene.v1"
        assert receive(client) == world
        sent = [frame(i, eye=EYE, vehicles=[vehicle("c1", "car", 0.0, -1.75)]) for i in range(3)]
        for message in sent:
            server.send_frame(message)
            assert receive(client) == message
        end = {"type": "end", "version": 1, "tick": 48, "outcome": "crossed"}
        server.send_loop_message(end)
        assert receive(client) == end


def test_a_late_renderer_gets_the_current_world_and_none_after_the_end(server: SceneServer) -> None:
    world = street_world()
    server.send_loop_message(world)
    with subscribe(server) as early:
        assert receive(early) == world
    with subscribe(server) as late:
        assert receive(late) == world
    server.send_loop_message({"type": "end", "version": 1, "tick": 1, "outcome": "timeout"})
    time.sleep(0.2)
    with subscribe(server) as after_end:
        first = frame(0, eye=EYE)
        server.send_frame(first)
        assert receive(after_end) == first  # no world in between


def test_a_replays_state_goes_to_every_renderer_and_to_late_ones_after_the_world(
        server: SceneServer) -> None:
    world = street_world()
    state = replay_message(t=1.25, duration=7.0, playing=False, speed=2.0)
    server.send_loop_message(world)
    with subscribe(server) as early:
        assert receive(early) == world
        server.send_loop_message(state)
        assert receive(early) == state
    with subscribe(server) as late:
        assert receive(late) == world
        assert receive(late) == state
    server.send_loop_message({"type": "end", "version": 1, "tick": 1, "outcome": "cleared"})
    time.sleep(0.2)
    with subscribe(server) as after_end:
        first = frame(0, eye=EYE)
        server.send_frame(first)
        assert receive(after_end) == first  # neither world nor replay state in between


def test_a_replay_control_goes_back_to_the_frame_sender_with_the_screen(
        server: SceneServer) -> None:
    with subscribe(server) as client:
        server.send_frame(frame(0, eye=EYE))  # the loop's address: where frames come from
        receive(client)
        control = {"type": "replay_control", "version": 1, "seek": 3.5}
        client.send(orjson.dumps(control).decode())
        assert server.reports("replay_control", 5.0) == [{**control, "screen": "centre"}]


def test_a_renderer_of_another_version_is_told_and_closed_with_4001(server: SceneServer) -> None:
    with connect(server.scene_url) as client:
        client.send(orjson.dumps({**SUBSCRIBE, "version": 2}).decode())
        assert receive(client) == {
            "type": "error", "code": "version",
            "message": "bikesim serves scene protocol 1; this renderer asked for 2"}
        with pytest.raises(ConnectionClosed):
            client.recv(timeout=5)
        assert client.close_code == 4001


@pytest.mark.parametrize("first", [{"type": "ping", "t0": 1.0}, "not json",
                                   {"type": "subscribe", "protocol": "other", "version": 1}])
def test_a_first_message_that_is_no_subscription_is_refused_with_4002(
        server: SceneServer, first: Any) -> None:
    with connect(server.scene_url) as client:
        client.send(first if isinstance(first, str) else orjson.dumps(first).decode())
        error = receive(client)
        assert (error["type"], error["code"]) == ("error", "subscribe")
        with pytest.raises(ConnectionClosed):
            client.recv(timeout=5)
        assert client.close_code == 4002


def test_ping_is_answered_on_the_loops_monotonic_clock(server: SceneServer) -> None:
    with subscribe(server) as client:
        before = time.monotonic_ns()
        client.send(orjson.dumps({"type": "ping", "t0": 1234.5}).decode())
        pong = receive(client)
        after = time.monotonic_ns()
    assert pong["type"] == "pong" and pong["t0"] == 1234.5
    assert before <= pong["server_ns"] <= after


def test_drawn_reports_go_back_to_the_frame_sender_with_the_screen(server: SceneServer) -> None:
    with subscribe(server, screen="left") as client:
        first = frame(0, eye=EYE)
        server.send_frame(first)
        assert receive(client) == first
        drawn = {"type": "drawn", "seq": 0, "tick": 0, "mono_ns": first["mono_ns"],
                 "drawn_ns": first["mono_ns"] + 20_000_000}
        client.send(orjson.dumps(drawn).decode())
        assert server.reports("drawn", 5.0) == [{**drawn, "screen": "left"}]


def test_a_renderer_that_never_reads_does_not_hold_up_another_and_its_frames_are_skipped(
        server: SceneServer) -> None:
    # A slow renderer: a small receive buffer, and a client that stops reading from its
    # socket once one message waits in its queue.
    slow_socket = socket.socket()
    slow_socket.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    slow_socket.connect(("127.0.0.1", server.http_port))
    count = 400
    crowd = [vehicle(f"v{i}", "car", float(i), -1.75, speed=10.0) for i in range(60)]
    with (subscribe(server, screen="left", sock=slow_socket, max_queue=1, close_timeout=0.2),
          subscribe(server, screen="right") as fast):
        for seq in range(count):
            server.send_frame(frame(seq, eye=EYE, vehicles=crowd))
            time.sleep(0.0005)
        received: list[int] = []
        while not received or received[-1] != count - 1:
            received.append(receive(fast)["seq"])
        assert received == sorted(received)  # never out of order
        time.sleep(1.5)
        report = server.reports("server", 3.0)[-1]
    assert report["frames_received"] == count and report["renderers"] == 2
    assert report["frames_skipped"] > 0
    # Each frame offered to each renderer was relayed or skipped, but for at most one being
    # sent and one waiting in the slow renderer's slot.
    offered = 2 * count
    assert offered - 2 <= report["frames_relayed"] + report["frames_skipped"] <= offered


def test_pages_and_package_files_are_served_with_their_types(server: SceneServer) -> None:
    response, _ = get(server, "/?screen=left")
    assert response.status == 302 and response.getheader("Location") == "/view?screen=left"
    response, body = get(server, "/view?screen=centre")
    assert response.status == 200
    assert response.getheader("Content-Type") == "text/html; charset=utf-8"
    assert response.getheader("Cache-Control") == "no-store"
    assert body == (STATIC / "view.html").read_bytes()
    for path, kind in [("three/three.module.js", "text/javascript"), ("view.js", "text/javascript"),
                       ("three/LICENSE", "text/plain")]:
        response, body = get(server, f"/static/{path}")
        assert response.status == 200, path
        assert response.getheader("Content-Type") == f"{kind}; charset=utf-8"
        node = STATIC
        for part in path.split("/"):
            node = node / part
        assert body == node.read_bytes()


@pytest.mark.parametrize("path", ["/static/../server.py", "/static/%2e%2e/server.py",
                                  "/static/three/../../server.py", "/static/", "/static/three",
                                  "/static/.hidden", "/static/nothing.js", "/elsewhere",
                                  "/static//etc/passwd"])
def test_anything_else_is_not_found(server: SceneServer, path: str) -> None:
    response, _ = get(server, path)
    assert response.status == 404


def test_the_end_of_stdin_closes_the_renderers_reports_and_exits_0_within_2_s(
        server: SceneServer) -> None:
    with subscribe(server) as client:
        server.send_frame(frame(0, eye=EYE))
        receive(client)
        started = time.monotonic()
        server.close_stdin()
        assert server.process.wait(timeout=2) == 0
        assert time.monotonic() - started < 2, time.monotonic() - started
        with pytest.raises(ConnectionClosed):
            client.recv(timeout=2)
    final = server.reports("server", 2.0)
    assert final and final[-1]["frames_received"] == 1
    assert server.process.stdout is not None and server.process.stdout.read() == b""


def test_a_stdin_line_that_is_no_world_or_end_is_logged_and_the_relay_goes_on(
        server: SceneServer, tmp_path: Path) -> None:
    assert server.process.stdin is not None
    with subscribe(server) as client:
        server.process.stdin.write(b"not json\n\xff\xfe\n" + orjson.dumps({"type": "frame"}) + b"\n")
        server.process.stdin.flush()
        world = street_world()
        server.send_loop_message(world)
        assert receive(client) == world
    log = (tmp_path / "server.log").read_text().splitlines()
    assert len(log) == 3 and all(line.startswith("bikesim view server: stdin: ") for line in log)


def test_the_end_of_stdin_exits_within_2_s_even_with_a_renderer_that_stopped_reading(
        server: SceneServer) -> None:
    stuck_socket = socket.socket()
    stuck_socket.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    stuck_socket.connect(("127.0.0.1", server.http_port))
    crowd = [vehicle(f"v{i}", "car", float(i), -1.75) for i in range(60)]
    with subscribe(server, sock=stuck_socket, max_queue=1, close_timeout=0.2):
        for seq in range(200):
            server.send_frame(frame(seq, eye=EYE, vehicles=crowd))
        time.sleep(0.5)
        assert server.reports("server", 2.0)[-1]["frames_skipped"] > 0  # it is stuck
        started = time.monotonic()
        server.close_stdin()
        assert server.process.wait(timeout=2) == 0
        assert time.monotonic() - started < 2, time.monotonic() - started
