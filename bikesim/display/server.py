"""The view server: a process of its own that hands the scene stream to every renderer.

``python -m bikesim.display.server --http-fd FD`` serves, on the listening TCP socket FD that
its parent bound and passed down (so a port in use is refused before anything starts), the
built-in view at ``/view``, its files under ``/static/``, and the scene protocol's WebSocket at
``/scene`` (docs/scene-protocol.md). ``--http HOST:PORT`` binds the socket itself instead.

What it is fed, and what it tells the loop:

- It binds a UDP socket on 127.0.0.1 for frames and prints one line on stdout,
  ``{"type": "ready", "udp_port": N, "http_port": M}``; stdout stays quiet after it.
- Each UDP datagram is one ``frame`` message's JSON. Each renderer has a slot holding the
  newest frame it has not been sent and a sender that sends the slot whenever the renderer is
  ready: a frame overwritten before it went out is skipped for that renderer (and counted),
  never queued, and the datagram handler never waits for anyone.
- Each stdin line is a ``world``, ``replay``, ``end`` or ``rest`` message for every renderer;
  the latest world, and in a replay its latest playback state, go to renderers that join
  during a trial, and the latest rest to those that join between trials.
  End of stdin ends the session: the server closes its renderers and exits 0.
- To the address the last frame came from it sends, by UDP, each renderer's ``drawn``,
  ``world_ready`` and ``replay_control`` message (with the renderer's ``screen`` added), and once
  a second, and at the end, a ``server``
  message with its counts.

Logs go to stderr, and only for real problems.
"""

from __future__ import annotations

import argparse
import asyncio
import collections
import email.utils
import http
import importlib.resources
import re
import signal
import socket
import sys
import time
import urllib.parse
from collections.abc import Sequence
from dataclasses import dataclass, field
from importlib.resources.abc import Traversable
from typing import Any

import orjson
from websockets.asyncio.server import Server, ServerConnection, serve
from websockets.datastructures import Headers
from websockets.exceptions import ConnectionClosed
from websockets.http11 import Request, Response
from websockets.typing import Subprotocol

from bikesim.display.protocol import PROTOCOL, VERSION

SUBPROTOCOL = Subprotocol(f"{PROTOCOL}.v{VERSION}")
SCENE_PATH = "/scene"
VIEW_PATH = "/view"
STATIC_PREFIX = "/static/"

# Close codes for a refused renderer (docs/scene-protocol.md, "Connecting").
CLOSE_VERSION = 4001
CLOSE_SUBSCRIBE = 4002

# How often the server reports its counts to the loop [s].
REPORT_PERIOD_S = 1.0
# How long the end of the session waits for renderers to acknowledge their close [s]; a
# renderer that stopped reading must not hold the session's end up.
CLOSE_TIMEOUT_S = 0.5
# A world message can hold thousands of lane points: far beyond asyncio's 64 KiB line limit.
MAX_STDIN_LINE = 64 * 2**20
# The kernel's send buffer for each renderer [B]. Frames waiting in a large buffer would reach
# a slow renderer late instead of being skipped; a few frames' worth is all a renderer needs.
RENDERER_SNDBUF = 64 * 1024

CONTENT_TYPES = {
    ".html": "text/html; charset=utf-8",
    ".js": "text/javascript; charset=utf-8",
    ".mjs": "text/javascript; charset=utf-8",
    ".css": "text/css; charset=utf-8",
    ".json": "application/json",
    ".png": "image/png",
}
# LICENSE, THREE_VERSION, SHA256SUMS and anything else without a known suffix.
DEFAULT_CONTENT_TYPE = "text/plain; charset=utf-8"
# One path segment under /static/: no "..", no hidden files, no separators.
_SAFE_SEGMENT = re.compile(r"[A-Za-z0-9_-][A-Za-z0-9._-]*")


def log(message: str) -> None:
    print(f"bikesim view server: {message}", file=sys.stderr, flush=True)


def static_root() -> Traversable:
    return importlib.resources.files("bikesim.display") / "static"


def static_file(relative: str) -> Traversable | None:
    """The package file at ``relative`` under display/static, or None for anything else
    (a missing file, a folder, ``..`` or any segment that could leave the folder)."""
    segments = relative.split("/")
    if not segments or not all(_SAFE_SEGMENT.fullmatch(s) for s in segments):
        return None
    node = static_root()
    for segment in segments:
        node = node / segment
    return node if node.is_file() else None


def content_type(name: str) -> str:
    suffix = name[name.rfind("."):] if "." in name else ""
    return CONTENT_TYPES.get(suffix.lower(), DEFAULT_CONTENT_TYPE)


def _response(status: http.HTTPStatus, body: bytes, ctype: str,
              extra: Sequence[tuple[str, str]] = ()) -> Response:
    headers = Headers([
        ("Date", email.utils.formatdate(usegmt=True)),
        ("Connection", "close"),
        ("Content-Length", str(len(body))),
        ("Content-Type", ctype),
        *extra,
    ])
    return Response(status.value, status.phrase, headers, body)


def process_request(connection: ServerConnection, request: Request) -> Response | None:
    """Answer plain HTTP requests; let only ``/scene`` go on to the WebSocket handshake."""
    url = urllib.parse.urlsplit(request.path)
    path = urllib.parse.unquote(url.path)
    if path == SCENE_PATH:
        return None
    if path == "/":
        location = VIEW_PATH + (f"?{url.query}" if url.query else "")
        return _response(http.HTTPStatus.FOUND, b"", DEFAULT_CONTENT_TYPE, [("Location", location)])
    if path == VIEW_PATH:
        page = static_root() / "view.html"
        return _response(http.HTTPStatus.OK, page.read_bytes(), CONTENT_TYPES[".html"],
                         [("Cache-Control", "no-store")])
    if path.startswith(STATIC_PREFIX):
        found = static_file(path[len(STATIC_PREFIX):])
        if found is not None:
            return _response(http.HTTPStatus.OK, found.read_bytes(), content_type(found.name),
                             [("Cache-Control", "no-cache")])
    return connection.respond(http.HTTPStatus.NOT_FOUND, "Not Found\n")


def select_subprotocol(connection: ServerConnection,
                       subprotocols: Sequence[Subprotocol]) -> Subprotocol | None:
    """Accept ``bikesim.scene.v1`` when offered, and a renderer that offers none."""
    return SUBPROTOCOL if SUBPROTOCOL in subprotocols else None


@dataclass
class Counts:
    """What the server reports to the loop in its ``server`` message."""

    frames_received: int = 0
    frames_relayed: int = 0
    frames_skipped: int = 0


@dataclass(eq=False)
class Renderer:
    """One subscribed renderer: the messages it must be sent in order (hello, world, end,
    pong), and the slot with the newest frame it has not been sent yet."""

    connection: ServerConnection
    screen: str
    counts: Counts
    # Each message with whether it is a frame (counted as relayed once sent).
    ordered: collections.deque[tuple[str, bool]] = field(default_factory=collections.deque)
    slot: str | None = None
    wake: asyncio.Event = field(default_factory=asyncio.Event)

    def offer_frame(self, frame: str) -> None:
        if self.slot is not None:
            self.counts.frames_skipped += 1
        self.slot = frame
        self.wake.set()

    def send_in_order(self, message: str, *, after_pending_frame: bool) -> None:
        """Queue a message that must arrive. A world or an end goes after the frame already
        waiting in the slot, which belongs before it."""
        if after_pending_frame and self.slot is not None:
            self.ordered.append((self.slot, True))
            self.slot = None
        self.ordered.append((message, False))
        self.wake.set()

    async def run_sender(self) -> None:
        """Send whatever is due, whenever the renderer is ready for it."""
        try:
            while True:
                await self.wake.wait()
                self.wake.clear()
                while self.ordered or self.slot is not None:
                    if self.ordered:
                        message, is_frame = self.ordered.popleft()
                    else:
                        assert self.slot is not None
                        message, is_frame, self.slot = self.slot, True, None
                    await self.connection.send(message)
                    self.counts.frames_relayed += is_frame
        except ConnectionClosed:
            pass


class ViewServer:
    """The relay between the loop (stdin, UDP) and the renderers (WebSocket)."""

    def __init__(self) -> None:
        self.counts = Counts()
        self.renderers: set[Renderer] = set()
        self.world: str | None = None
        self.replay: str | None = None  # a replay's latest playback state
        self.rest: str | None = None  # the rest scene between two trials
        self.frame_source: tuple[str, int] | None = None
        self.udp: asyncio.DatagramTransport | None = None

    # -- from the loop ------------------------------------------------------------------------

    def frame_arrived(self, data: bytes, source: tuple[str, int]) -> None:
        self.counts.frames_received += 1
        self.frame_source = source
        try:
            frame = data.decode("utf-8")
        except UnicodeDecodeError:
            log(f"a frame datagram from {source[0]}:{source[1]} is not UTF-8; dropped")
            return
        for renderer in self.renderers:
            renderer.offer_frame(frame)

    def loop_message(self, line: bytes) -> None:
        """One stdin line: a world, a replay's playback state or a rest (kept for late
        joiners) or an end (which clears the world and the replay)."""
        message = _json_object(line)
        if message is None:
            if line.strip():
                log(f"stdin: not a JSON object, ignored: {line[:80]!r}")
            return
        text = line.decode("utf-8").strip()
        kind = message.get("type")
        if kind not in ("world", "replay", "end", "rest"):
            log(f"stdin: a {kind!r} message, ignored; only world, replay, end and rest come this way")
            return
        for renderer in self.renderers:
            renderer.send_in_order(text, after_pending_frame=True)
        self.rest = text if kind == "rest" else None if kind == "world" else self.rest
        if kind == "replay":
            self.replay = text
        elif kind != "rest":
            self.world = text if kind == "world" else None
            self.replay = None

    def report(self, message: dict[str, Any]) -> None:
        """Send one message to the loop, at the address its frames come from."""
        if self.udp is not None and self.frame_source is not None:
            self.udp.sendto(orjson.dumps(message), self.frame_source)

    def report_counts(self) -> None:
        self.report({"type": "server", "version": VERSION,
                     "frames_received": self.counts.frames_received,
                     "frames_relayed": self.counts.frames_relayed,
                     "frames_skipped": self.counts.frames_skipped,
                     "renderers": len(self.renderers)})

    # -- from the renderers -------------------------------------------------------------------

    async def handle(self, connection: ServerConnection) -> None:
        renderer = await self._subscribe(connection)
        if renderer is None:
            return
        sender = asyncio.create_task(renderer.run_sender())
        try:
            async for message in connection:
                self._renderer_message(renderer, message)
        except ConnectionClosed:
            pass
        finally:
            self.renderers.discard(renderer)
            sender.cancel()

    async def _subscribe(self, connection: ServerConnection) -> Renderer | None:
        try:
            first = await connection.recv()
        except ConnectionClosed:
            return None
        request = _json_object(first)
        if (request is None or request.get("type") != "subscribe"
                or request.get("protocol") != PROTOCOL):
            await _refuse(connection, "subscribe", CLOSE_SUBSCRIBE,
                          f'the first message must be {{"type": "subscribe", "protocol": '
                          f'"{PROTOCOL}", "version": {VERSION}, "screen": NAME}}')
            return None
        version = request.get("version")
        if version != VERSION or isinstance(version, bool):
            await _refuse(connection, "version", CLOSE_VERSION,
                          f"bikesim serves scene protocol {VERSION}; this renderer asked for "
                          f"{orjson.dumps(version).decode()}")
            return None
        screen = request.get("screen", "centre")
        renderer = Renderer(connection, screen if isinstance(screen, str) else "centre",
                            self.counts)
        _limit_send_buffer(connection)
        # No await from here on: the renderer gets hello, the current world and then every
        # message and frame, none missed and none twice.
        renderer.send_in_order(orjson.dumps({"type": "hello", "protocol": PROTOCOL,
                                             "version": VERSION, "clock": "monotonic_ns"}).decode(),
                               after_pending_frame=False)
        for joined in (self.world, self.replay, self.rest):
            if joined is not None:
                renderer.send_in_order(joined, after_pending_frame=False)
        self.renderers.add(renderer)
        self.report_counts()  # the loop may be waiting for its first renderer
        return renderer

    def _renderer_message(self, renderer: Renderer, message: str | bytes) -> None:
        request = _json_object(message)
        kind = request.get("type") if request is not None else None
        if request is not None and kind == "ping":
            pong = {"type": "pong", "t0": request.get("t0"), "server_ns": time.monotonic_ns()}
            renderer.send_in_order(orjson.dumps(pong).decode(), after_pending_frame=False)
        elif request is not None and kind in ("drawn", "world_ready", "replay_control"):
            self.report({**request, "screen": renderer.screen})
        else:
            log(f"renderer {renderer.screen!r}: unexpected message ignored: {str(message)[:80]!r}")


def _json_object(message: str | bytes) -> dict[str, Any] | None:
    try:
        value = orjson.loads(message)
    except orjson.JSONDecodeError:
        return None
    return value if isinstance(value, dict) else None


async def _refuse(connection: ServerConnection, code: str, close_code: int, message: str) -> None:
    try:
        await connection.send(orjson.dumps({"type": "error", "code": code,
                                            "message": message}).decode())
        await connection.close(close_code, code)
    except ConnectionClosed:
        pass


def _limit_send_buffer(connection: ServerConnection) -> None:
    sock = connection.transport.get_extra_info("socket")
    if sock is not None:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, RENDERER_SNDBUF)


class _FrameDatagrams(asyncio.DatagramProtocol):
    def __init__(self, server: ViewServer) -> None:
        self.server = server

    def datagram_received(self, data: bytes, addr: tuple[str, int]) -> None:
        self.server.frame_arrived(data, addr)

    def error_received(self, exc: Exception) -> None:
        # A report to a loop that has gone: nothing to do, the session is ending.
        pass


async def _read_stdin(server: ViewServer) -> None:
    loop = asyncio.get_running_loop()
    reader = asyncio.StreamReader(limit=MAX_STDIN_LINE)
    await loop.connect_read_pipe(lambda: asyncio.StreamReaderProtocol(reader), sys.stdin.buffer)
    while line := await reader.readline():
        server.loop_message(line)


async def _report_periodically(server: ViewServer) -> None:
    while True:
        await asyncio.sleep(REPORT_PERIOD_S)
        server.report_counts()


async def run(http_socket: socket.socket, report_to: int | None = None) -> None:
    view = ViewServer()
    if report_to is not None:  # the loop's socket, known before its first frame
        view.frame_source = ("127.0.0.1", report_to)
    loop = asyncio.get_running_loop()
    udp, _ = await loop.create_datagram_endpoint(lambda: _FrameDatagrams(view),
                                                 local_addr=("127.0.0.1", 0))
    view.udp = udp
    websocket_server: Server = await serve(
        view.handle, sock=http_socket, process_request=process_request,
        select_subprotocol=select_subprotocol, close_timeout=CLOSE_TIMEOUT_S,
        # No permessage-deflate: on loopback or a lab network bandwidth is plenty, and
        # compressing every frame for every renderer would cost the CPU the loop runs on.
        compression=None)
    udp_port = udp.get_extra_info("sockname")[1]
    http_port = http_socket.getsockname()[1]
    sys.stdout.write(orjson.dumps({"type": "ready", "udp_port": udp_port,
                                   "http_port": http_port}).decode() + "\n")
    sys.stdout.flush()
    reporter = asyncio.create_task(_report_periodically(view))
    try:
        await _read_stdin(view)
    finally:
        reporter.cancel()
        view.report_counts()
        websocket_server.close()
        try:
            await asyncio.wait_for(websocket_server.wait_closed(), timeout=2 * CLOSE_TIMEOUT_S)
        except TimeoutError:
            log("a renderer did not close in time; leaving it")
        udp.close()


def _parse_host_port(text: str) -> tuple[str, int]:
    host, sep, port = text.rpartition(":")
    if not sep or not port.isdigit():
        raise argparse.ArgumentTypeError(f"{text!r}: expected HOST:PORT")
    return host or "127.0.0.1", int(port)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m bikesim.display.server",
                                     description=__doc__.split("\n\n")[0] if __doc__ else None)
    where = parser.add_mutually_exclusive_group(required=True)
    where.add_argument("--http-fd", type=int, metavar="FD",
                       help="an inherited TCP socket, already bound and listening")
    where.add_argument("--http", type=_parse_host_port, metavar="HOST:PORT",
                       help="bind and listen on HOST:PORT instead")
    parser.add_argument("--report-to", type=int, metavar="PORT",
                        help="the loop's UDP port on 127.0.0.1, to report to before its first "
                             "frame (by default: where the frames come from)")
    args = parser.parse_args(argv)
    # The session ends by closing stdin; Ctrl-C in the operator's terminal is the loop's to
    # handle, and must not kill the view before the trial is saved.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if args.http_fd is not None:
        http_socket = socket.socket(fileno=args.http_fd)
    else:
        http_socket = socket.create_server(args.http)
    asyncio.run(run(http_socket, args.report_to))
    return 0


if __name__ == "__main__":
    sys.exit(main())
