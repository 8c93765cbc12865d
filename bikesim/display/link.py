"""The view server as the lockstep loop sees it: a separate process, started once per session,
that the loop hands the scene to without ever waiting for it.

The parent binds the server's TCP port itself, before anything else starts, so that a port in
use or a bad host is refused as bad input; the process inherits the listening socket
(:mod:`bikesim.display.server`). Frames go to it as loopback UDP datagrams from a
non-blocking socket: when the server lags or has died, a datagram is dropped by the kernel or
refused, and counted, never queued. The world and end messages, once per trial and outside
the ticks, go down its standard input, one JSON line each. What the renderers report back
(``drawn``, and the server's own counts) comes back as datagrams on the same socket, and so
do the operator's commands from the console (``operator``), which :meth:`ViewServer.feedback`
also hands to :attr:`ViewServer.operator_sink` whoever reads them.

Bound to an address other than loopback, the server asks every request for a session token,
drawn here and shown once, in the URLs (:attr:`ViewServer.url`, :attr:`ViewServer.console_url`).
"""

from __future__ import annotations

import contextlib
import ipaddress
import os
import re
import secrets
import select
import socket
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from types import TracebackType
from typing import IO, Final, Self

import orjson

from bikesim.display.protocol import (
    MAX_DATAGRAM,
    STATUS_PREFIX,
    TOKEN_ENV,
    Message,
    decode,
    encode,
)
from bikesim.errors import BikesimError, InputError

DEFAULT_HOST: Final = "127.0.0.1"
READY_TIMEOUT_S: Final = 20.0
"""How long the server process may take to start (it imports websockets) [s]."""
WORLD_READY_TIMEOUT_S: Final = 30.0
"""How long a trial waits, before its first tick, for a renderer to build its street [s]."""
MAX_FEEDBACK_PER_POLL: Final = 64
"""Datagrams read back per poll at the most, so that a flood cannot hold up a tick."""

_ADDRESS = re.compile(r"^(?:(\[[^\]]+\]|[^:\[\]]+):)?(\d+)$")


def parse_view_address(address: str, option: str = "--view") -> tuple[str, int]:
    """(host, port) of ``[HOST:]PORT`` (an IPv6 host in brackets; no host: loopback)."""
    match = _ADDRESS.match(address.strip())
    if match is None or not 0 <= int(match.group(2)) <= 65535:
        raise InputError("expected [HOST:]PORT, e.g. 8766 or 127.0.0.1:8766 (port 0: any free "
                         "port)", field=option, value=address, has_value=True)
    host = match.group(1)
    return (DEFAULT_HOST if host is None else host.strip("[]")), int(match.group(2))


def is_loopback(host: str) -> bool:
    """Whether ``host`` (as ``[HOST:]PORT`` gives it) is this machine's loopback only."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False  # a name: it may resolve to anything


def listening_socket(address: str, option: str) -> socket.socket:
    """A TCP socket bound to ``[HOST:]PORT`` and listening; bad input when it cannot be."""
    host, port = parse_view_address(address, option)
    try:
        found = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM, flags=socket.AI_PASSIVE)
    except socket.gaierror as exc:
        raise InputError(f"cannot resolve the host: {exc.strerror}", field=option, value=address,
                         has_value=True) from None
    family, _, _, _, sockaddr = found[0]
    sock = socket.socket(family, socket.SOCK_STREAM)
    try:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        sock.bind(sockaddr)
        sock.listen(16)
    except OSError as exc:
        sock.close()
        raise InputError(f"cannot listen there: {exc.strerror or exc}", field=option,
                         value=address, has_value=True) from None
    return sock


class ViewServer:
    """The view server process for one session, serving ``[HOST:]PORT`` (``option`` names
    the command-line option it came from, for errors). Open it with ``with``.

    ``token``: the session's, which every request must carry; drawn afresh when the host is
    not loopback, None (no token asked for) when it is. ``renderers``: False for a server
    of the operator's console alone, whose trials never wait for a renderer's world."""

    def __init__(self, address: str, option: str = "--view", *, renderers: bool = True) -> None:
        self.address, self.option, self.renderers = address, option, renderers
        host, _ = parse_view_address(address, option)
        self.token = None if is_loopback(host) else secrets.token_urlsafe(18)
        self.process: subprocess.Popen[bytes] | None = None
        self._frames: socket.socket | None = None
        self.url = self.console_url = ""
        self.operator_sink: Callable[[Message], object] | None = None
        """Called with each ``operator`` message :meth:`feedback` reads, whoever reads it."""

    def __enter__(self) -> Self:
        listener = listening_socket(self.address, self.option)
        frames = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        frames.bind(("127.0.0.1", 0))
        frames.setblocking(False)
        env = dict(os.environ)
        env.pop(TOKEN_ENV, None)
        if self.token is not None:  # not on its command line, which anyone can read
            env[TOKEN_ENV] = self.token
        try:
            self.process = subprocess.Popen(
                [sys.executable, "-m", "bikesim.display.server", "--http-fd", str(listener.fileno()),
                 "--report-to", str(frames.getsockname()[1])],
                stdin=subprocess.PIPE, stdout=subprocess.PIPE, pass_fds=(listener.fileno(),),
                env=env)
            host, port = listener.getsockname()[:2]
        finally:
            listener.close()  # the server holds its own copy
        try:
            ready = self._ready_line()
            frames.connect(("127.0.0.1", int(ready["udp_port"])))
        except BaseException:
            frames.close()
            self.close()
            raise
        self._frames = frames
        shown = f"[{host}]" if ":" in host else host
        query = "" if self.token is None else f"?token={self.token}"
        self.url = f"http://{shown}:{port}/view{query}"
        self.console_url = f"http://{shown}:{port}/console{query}"
        return self

    def _ready_line(self) -> Message:
        assert self.process is not None and self.process.stdout is not None
        out = self.process.stdout
        readable, _, _ = select.select([out], [], [], READY_TIMEOUT_S)
        line = out.readline() if readable else b""
        try:
            ready = decode(line)
        except ValueError:
            ready = {}
        if ready.get("type") != "ready":
            raise BikesimError(f"the view server did not start (it printed {line[:200]!r} within "
                               f"{READY_TIMEOUT_S:g} s)")
        return ready

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 traceback: TracebackType | None) -> None:
        self.close()

    def close(self) -> None:
        """End the session's view: the server closes its renderers and exits."""
        if self._frames is not None:
            self._frames.close()
            self._frames = None
        process, self.process = self.process, None
        if process is None:
            return
        stdin: IO[bytes] | None = process.stdin
        if stdin is not None:
            with contextlib.suppress(OSError):  # it has died already
                stdin.close()
        try:
            process.wait(timeout=5.0)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()
        if process.stdout is not None:
            process.stdout.close()

    def send_frame(self, data: bytes) -> bool:
        """Hand one frame to the server; False when it was not taken (dropped)."""
        # A dead server's port refuses datagrams only now and then (the kernel's refusal
        # may be taken by a read of the reports): ask for the process instead, a cheap
        # non-blocking wait.
        if (self._frames is None or len(data) > MAX_DATAGRAM or self.process is None
                or self.process.poll() is not None):
            return False
        try:
            self._frames.send(data)
        except (BlockingIOError, ConnectionRefusedError, OSError):
            return False
        return True

    def send_status(self, message: Message) -> bool:
        """Hand the consoles a ``status`` message (:func:`~bikesim.display.protocol.status_message`)
        as a frame goes, never waiting; False when it was not taken."""
        data = encode(message)
        if not data.startswith(STATUS_PREFIX):
            raise ValueError("a status message starts with its type (status_message makes one)")
        return self.send_frame(data)

    def send_control(self, message: Message) -> bool:
        """Send a world, end, rest or session message; False when the server is gone."""
        process = self.process
        if process is None or process.stdin is None or process.poll() is not None:
            return False
        try:
            process.stdin.write(encode(message) + b"\n")
            process.stdin.flush()
        except (BrokenPipeError, OSError):
            return False
        return True

    def wait_for_renderer(self, waiting: Callable[[], object]) -> None:
        """Return once the server reports a renderer (a page showing the view); ``waiting()``
        is called once if none has joined yet."""
        told = False
        while True:
            if any(message.get("type") == "server" and message.get("renderers", 0) > 0
                   for message in self.feedback()):
                return
            if self.process is None or self.process.poll() is not None:
                raise BikesimError("the view server stopped before a renderer joined")
            if not told:
                waiting()
                told = True
            time.sleep(0.05)

    def wait_for_world(self, trial: object, timeout_s: float = WORLD_READY_TIMEOUT_S) -> float | None:
        """Wait until a renderer reports the world of ``trial`` built and ready to draw; return
        how long it took it [ms], or None when no renderer is there to wait for (or none was
        ready within ``timeout_s``)."""
        if not self.renderers:
            return None
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            for message in self.feedback():
                kind = message.get("type")
                if kind == "world_ready" and message.get("trial") == trial:
                    build_ms = message.get("build_ms")
                    return float(build_ms) if isinstance(build_ms, int | float) else 0.0
                if kind == "server" and message.get("renderers", 0) == 0:
                    return None
            if self.process is None or self.process.poll() is not None:
                return None
            time.sleep(0.01)
        return None

    def feedback(self) -> Iterator[Message]:
        """What the renderers, the consoles and the server reported since the last call
        (non-blocking). Each ``operator`` message also goes to :attr:`operator_sink`."""
        frames = self._frames
        if frames is None:
            return
        for _ in range(MAX_FEEDBACK_PER_POLL):
            try:
                data = frames.recv(MAX_DATAGRAM)
            except (BlockingIOError, ConnectionRefusedError, OSError):
                return
            try:
                message = decode(data)
            except (ValueError, orjson.JSONDecodeError):
                continue  # not ours: the loop never stops for a bad datagram
            if message["type"] == "operator" and self.operator_sink is not None:
                self.operator_sink(message)
            yield message

    def poll(self) -> list[Message]:
        """Read everything reported so far (between trials, when no stream reads it), so that
        the operator's commands reach :attr:`operator_sink`; returns what was read."""
        read: list[Message] = []
        while batch := list(self.feedback()):
            read += batch
        return read
