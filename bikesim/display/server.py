"""The view server: a process of its own that hands the scene stream to every renderer.

``python -m bikesim.display.server --http-fd FD`` serves, on the listening TCP socket FD that
its parent bound and passed down (so a port in use is refused before anything starts), the
built-in view at ``/view``, its files under ``/static/``, and the scene protocol's WebSocket at
``/scene`` (docs/scene-protocol.md); and the operator's console at ``/console``, with its
WebSocket at ``/operator``. ``--http HOST:PORT`` binds the socket itself instead.

With a session token (``$BIKESIM_VIEW_TOKEN``, set by the loop when the server is bound to an
address other than loopback), every request, page, file or WebSocket, must carry it: as
``?token=`` in its URL or in the cookie a page loaded with it sets. Any other is refused, 401.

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
  A ``session`` line (the participant's plan and progress) goes to the consoles only, and a
  UDP datagram starting ``{"type":"status"`` (the loop's timing and the link's health) too;
  the consoles also get every world, frame, end and rest.
  End of stdin ends the session: the server closes its renderers and exits 0.
- To the address the last frame came from it sends, by UDP, each renderer's ``drawn``,
  ``world_ready`` and ``replay_control`` message (with the renderer's ``screen`` added), and once
  a second, and at the end, a ``server``
  message with its counts. The console that drives the session (the first to connect; the
  next in line when it leaves) sends operator commands; each goes to the loop the same way, as
  ``{"type": "operator", "command", "text"?, "mono_ns", "time"}``. The other consoles watch:
  their commands are refused and never reach the loop.

Logs go to stderr, and only for real problems.
"""

from __future__ import annotations

import argparse
import asyncio
import collections
import datetime
import email.utils
import hmac
import http
import importlib.resources
import os
import re
import signal
import socket
import sys
import time
import urllib.parse
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from importlib.resources.abc import Traversable
from typing import Any

import orjson
from websockets.asyncio.server import Server, ServerConnection, serve
from websockets.datastructures import Headers
from websockets.exceptions import ConnectionClosed
from websockets.http11 import Request, Response
from websockets.typing import Subprotocol

from bikesim.display.protocol import (
    MAX_NOTE_CHARS,
    OPERATOR_COMMANDS,
    PROTOCOL,
    STATUS_PREFIX,
    TOKEN_ENV,
    VERSION,
)

SUBPROTOCOL = Subprotocol(f"{PROTOCOL}.v{VERSION}")
SCENE_PATH = "/scene"
VIEW_PATH = "/view"
CONSOLE_PATH = "/console"
OPERATOR_PATH = "/operator"
TOKEN_COOKIE = "bikesim_token"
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


def request_token(request: Request) -> str | None:
    """The session token a request carries: its URL's ``token`` or the page's cookie."""
    query = urllib.parse.parse_qs(urllib.parse.urlsplit(request.path).query)
    if query.get("token"):
        return query["token"][0]
    for header in request.headers.get_all("Cookie"):
        for part in header.split(";"):
            name, _, value = part.strip().partition("=")
            if name == TOKEN_COOKIE:
                return value
    return None


def access_checker(token: str | None
                   ) -> Callable[[ServerConnection, Request], Response | None]:
    """:func:`process_request`, refusing (401) every request without ``token`` when one is
    set; a page asked for with the token sets it as a cookie, for its files and sockets."""
    if token is None:
        return process_request

    def checked(connection: ServerConnection, request: Request) -> Response | None:
        carried = request_token(request)
        if carried is None or not hmac.compare_digest(carried.encode(), token.encode()):
            return connection.respond(http.HTTPStatus.UNAUTHORIZED,
                                      "This session's token is required: open the URL bikesim "
                                      "printed at the start, with its ?token=.\n")
        response = process_request(connection, request)
        if response is not None and response.status_code == http.HTTPStatus.OK:
            response.headers["Set-Cookie"] = (f"{TOKEN_COOKIE}={token}; Path=/; HttpOnly; "
                                              "SameSite=Strict")
        return response

    return checked


def _page(name: str) -> Response:
    page = static_root() / name
    return _response(http.HTTPStatus.OK, page.read_bytes(), CONTENT_TYPES[".html"],
                     [("Cache-Control", "no-store")])


def process_request(connection: ServerConnection, request: Request) -> Response | None:
    """Answer plain HTTP requests; let only ``/scene`` and ``/operator`` go on to the
    WebSocket handshake."""
    url = urllib.parse.urlsplit(request.path)
    path = urllib.parse.unquote(url.path)
    if path in (SCENE_PATH, OPERATOR_PATH):
        return None
    if path == "/":
        location = VIEW_PATH + (f"?{url.query}" if url.query else "")
        return _response(http.HTTPStatus.FOUND, b"", DEFAULT_CONTENT_TYPE, [("Location", location)])
    if path == VIEW_PATH:
        return _page("view.html")
    if path == CONSOLE_PATH:
        return _page("console.html")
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
    """The relay between the loop (stdin, UDP) and the renderers and consoles (WebSocket)."""

    def __init__(self) -> None:
        self.counts = Counts()
        self.renderers: set[Renderer] = set()
        # The consoles in the order they connected: the first drives, the others watch.
        self.consoles: list[Renderer] = []
        self.session: str | None = None  # the latest session message, for a console joining
        self.status: str | None = None  # the loop's latest status
        self.world: str | None = None
        self.replay: str | None = None  # a replay's latest playback state
        self.rest: str | None = None  # the rest scene between two trials
        self.frame_source: tuple[str, int] | None = None
        self.udp: asyncio.DatagramTransport | None = None

    # -- from the loop ------------------------------------------------------------------------

    def frame_arrived(self, data: bytes, source: tuple[str, int]) -> None:
        self.frame_source = source
        try:
            text = data.decode("utf-8")
        except UnicodeDecodeError:
            log(f"a datagram from {source[0]}:{source[1]} is not UTF-8; dropped")
            return
        if data.startswith(STATUS_PREFIX):
            self.status = text
            for console in self.consoles:
                console.send_in_order(text, after_pending_frame=False)
            return
        self.counts.frames_received += 1
        for renderer in (*self.renderers, *self.consoles):
            renderer.offer_frame(text)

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
        if kind == "session":
            self.session = text
            for console in self.consoles:
                console.send_in_order(text, after_pending_frame=False)
            return
        if kind not in ("world", "replay", "end", "rest"):
            log(f"stdin: a {kind!r} message, ignored; only world, replay, end, rest and session "
                "come this way")
            return
        for renderer in (*self.renderers, *self.consoles):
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
                     "renderers": len(self.renderers), "consoles": len(self.consoles)})

    # -- from the renderers -------------------------------------------------------------------

    async def handle(self, connection: ServerConnection) -> None:
        if connection.request is not None and \
                urllib.parse.urlsplit(connection.request.path).path == OPERATOR_PATH:
            await self._console(connection)
            return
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


    # -- from the consoles ---------------------------------------------------------------------

    async def _console(self, connection: ServerConnection) -> None:
        """One operator's console: told its role, then the session, the latest status and
        world, and from then on what the renderers get and every session and status."""
        console = Renderer(connection, "console", Counts())
        _limit_send_buffer(connection)
        # No await until it is listed: nothing the loop sends in between is missed.
        role = "watcher" if self.consoles else "driver"
        console.send_in_order(_role_message(role), after_pending_frame=False)
        for joined in (self.session, self.status, self.world):
            if joined is not None:
                console.send_in_order(joined, after_pending_frame=False)
        self.consoles.append(console)
        sender = asyncio.create_task(console.run_sender())
        try:
            async for message in connection:
                self._console_message(console, message)
        except ConnectionClosed:
            pass
        finally:
            was_driving = self.consoles and self.consoles[0] is console
            self.consoles.remove(console)
            sender.cancel()
            if was_driving and self.consoles:  # the next in line drives now
                self.consoles[0].send_in_order(_role_message("driver"),
                                               after_pending_frame=False)

    def _console_message(self, console: Renderer, message: str | bytes) -> None:
        """An operator's command from ``console``: to the loop when it drives the session and
        the command is one of :data:`OPERATOR_COMMANDS`; refused (and answered) otherwise."""
        request = _json_object(message)
        if request is None or request.get("type") != "operator":
            log(f"console: unexpected message ignored: {str(message)[:80]!r}")
            return
        command, text = request.get("command"), request.get("text")
        refusal = None
        if self.consoles[0] is not console:
            refusal = ("watcher", "another console drives this session; this one watches")
        elif command not in OPERATOR_COMMANDS:
            refusal = ("command", f"unknown command {command!r}; the console sends one of "
                                  f"{', '.join(OPERATOR_COMMANDS)}")
        elif command == "note" and (not isinstance(text, str) or not text.strip()
                                    or len(text) > MAX_NOTE_CHARS):
            refusal = ("note", f"a note is text of 1 to {MAX_NOTE_CHARS} characters")
        if refusal is not None:
            console.send_in_order(orjson.dumps({"type": "error", "code": refusal[0],
                                                "message": refusal[1]}).decode(),
                                  after_pending_frame=False)
            return
        forwarded: dict[str, Any] = {"type": "operator", "command": command,
                                     "mono_ns": time.monotonic_ns(),
                                     "time": _utc_now()}
        if command == "note":
            forwarded["text"] = text
        self.report(forwarded)
        console.send_in_order(orjson.dumps({**forwarded, "type": "operator_sent"}).decode(),
                              after_pending_frame=False)


def _role_message(role: str) -> str:
    return orjson.dumps({"type": "console", "version": VERSION, "role": role}).decode()


def _utc_now() -> str:
    """The wall clock now, ISO 8601 in UTC to the millisecond (what a note's time is)."""
    return datetime.datetime.now(datetime.UTC).isoformat(timespec="milliseconds")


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


async def _flush(view: ViewServer) -> None:
    """Let every renderer and console be sent what is due to it (the last trial's end, the
    session's last progress) before they are closed, waiting no longer than
    :data:`CLOSE_TIMEOUT_S` for a slow one."""
    loop = asyncio.get_running_loop()
    deadline = loop.time() + CLOSE_TIMEOUT_S
    while loop.time() < deadline and any(
            peer.ordered or peer.slot is not None for peer in (*view.renderers, *view.consoles)):
        await asyncio.sleep(0.01)


async def run(http_socket: socket.socket, report_to: int | None = None,
              token: str | None = None) -> None:
    view = ViewServer()
    if report_to is not None:  # the loop's socket, known before its first frame
        view.frame_source = ("127.0.0.1", report_to)
    loop = asyncio.get_running_loop()
    udp, _ = await loop.create_datagram_endpoint(lambda: _FrameDatagrams(view),
                                                 local_addr=("127.0.0.1", 0))
    view.udp = udp
    websocket_server: Server = await serve(
        view.handle, sock=http_socket, process_request=access_checker(token),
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
        await _flush(view)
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
    asyncio.run(run(http_socket, args.report_to, os.environ.get(TOKEN_ENV) or None))
    return 0


if __name__ == "__main__":
    sys.exit(main())
