"""The device link: the one adapter between the simulator PC and a rig's microcontroller.

:class:`DeviceLink` is the PC's end of a UDP link (``docs/rig-protocol.md``): it reads the
rig's sensor packets without blocking, keeps the newest by sequence number and counts
what it refuses, and sends commands clamped to the device's limits. :class:`RigEndpoint`
is the rig's end, for tests and a virtual rig. Both take addresses ``udp://HOST:PORT``
(an IPv6 host in brackets); time is the caller's: every call that needs it takes
``now_ns`` [ns] on the PC's monotonic clock.
"""

from __future__ import annotations

import contextlib
import os
import re
import select
import socket
from collections import deque
from collections.abc import Iterator
from dataclasses import dataclass, replace
from pathlib import Path
from types import TracebackType
from typing import Any, Final, Self

from bikesim.errors import BikesimError, InputError
from bikesim.hil.protocol import (
    FAILSAFE_COMMAND,
    SEQ_MODULUS,
    CommandPacket,
    DeviceLimits,
    PacketError,
    SensorPacket,
    clamp_report,
)

MAX_DRAIN: Final = 1024
"""Datagrams one :meth:`DeviceLink.poll` reads at most, so that a flood cannot hold up the
real-time loop; the rest wait for the next poll."""

RECENT_SEQUENCES: Final = 64
"""Accepted sequence numbers remembered to recognise a duplicate."""

RESYNC_AFTER: Final = 16
"""Consecutive out-of-order packets after which the link takes the sender to have restarted
its count and accepts the latest one."""

LATE_WINDOW_S: Final = 10.0
"""s over which the fastest transit is remembered as the reference of "late". Long enough
to ride out a burst of delay, short enough that two free-running clocks drifting by
100 ppm move the reference by only 1 ms."""

_DATAGRAM_MAX = 65_536
_PROC_UDP, _PROC_UDP6 = Path("/proc/net/udp"), Path("/proc/net/udp6")
_INODE_COLUMN, _DROPS_COLUMN = 9, 12  # of a socket's row in those tables (proc(5))
_ADDRESS = re.compile(r"udp://(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9.-]+):([0-9]{1,5})")


class LinkError(BikesimError):
    """The link was used while closed, or its socket failed while running."""


def parse_udp(address: str, option: str | None = None) -> tuple[str, int]:
    """(host, port) of ``udp://HOST:PORT``; HOST is a name, an IPv4 address or an IPv6
    address in brackets (returned without them), PORT 0 to 65535. Anything else is an
    :class:`InputError` naming the address, and the command-line ``option`` that gave it."""
    match = _ADDRESS.fullmatch(address) if isinstance(address, str) else None
    if match is None:
        raise InputError("not a UDP address: expected udp://HOST:PORT", field=option, value=address,
                         has_value=True)
    host, port = match.group(1), int(match.group(2))
    if port > 65_535:
        raise InputError(f"port {port} is out of range 0 to 65535", field=option, value=address,
                         has_value=True)
    return host.strip("[]"), port


def format_udp(sockaddr: tuple[Any, ...]) -> str:
    """``udp://HOST:PORT`` of a socket address (IPv4 or IPv6)."""
    host, port = str(sockaddr[0]), int(sockaddr[1])
    return f"udp://[{host}]:{port}" if ":" in host else f"udp://{host}:{port}"


def newer(a: int, b: int) -> bool:
    """Whether sequence number ``a`` comes after ``b`` in 32-bit serial-number arithmetic
    (RFC 1982): ``0 < (a − b) mod 2³² < 2³¹``. So 1 is newer than 2³² − 2; two numbers
    exactly 2³¹ apart are neither newer than the other."""
    return 0 < (a - b) % SEQ_MODULUS < SEQ_MODULUS // 2


def _resolve(address: str, *, passive: bool, family: int = socket.AF_UNSPEC,
             option: str | None = None) -> tuple[int, Any]:
    host, port = parse_udp(address, option)
    flags = socket.AI_PASSIVE if passive else 0
    try:
        found = socket.getaddrinfo(host, port, family, socket.SOCK_DGRAM, 0, flags)
    except socket.gaierror as exc:
        raise InputError(f"cannot resolve the host: {exc.strerror}", field=option, value=address,
                         has_value=True) from None
    if not found:
        raise InputError("the host has no address", field=option, value=address, has_value=True)
    return found[0][0], found[0][4]


class _UdpEnd:
    """A non-blocking UDP socket bound to ``local``, opened by ``with``; ``option``: the
    command-line option that gave its addresses, which its errors name."""

    def __init__(self, local: str, remote: str | None, option: str | None = None) -> None:
        self._option = option
        parse_udp(local, option)
        if remote is not None and parse_udp(remote, option)[1] == 0:
            raise InputError("cannot send to port 0", field=option, value=remote, has_value=True)
        self._local = local
        self._remote_address = remote
        self._remote: Any = None
        self._sender: Any = None
        self._socket: socket.socket | None = None
        self._buffer = bytearray(_DATAGRAM_MAX)
        self._view = memoryview(self._buffer)

    def __enter__(self) -> Self:
        if self._socket is not None:
            raise LinkError(f"{self._local} is already open")
        option = self._option
        family, sockaddr = _resolve(self._local, passive=True, option=option)
        remote = None
        if self._remote_address is not None:
            remote = _resolve(self._remote_address, passive=False, family=family, option=option)[1]
        sock = socket.socket(family, socket.SOCK_DGRAM)
        try:
            sock.bind(sockaddr)
        except OSError as exc:
            sock.close()
            raise InputError(f"cannot bind: {exc.strerror or exc}", field=option, value=self._local,
                             has_value=True) from None
        sock.setblocking(False)
        self._socket = sock
        self._remote = remote
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 traceback: TracebackType | None) -> None:
        self.close()

    def close(self) -> None:
        if self._socket is not None:
            self._socket.close()
            self._socket = None

    def _open(self) -> socket.socket:
        if self._socket is None:
            raise LinkError(f"the link on {self._local} is not open (use it in a with block)")
        return self._socket

    @property
    def local_address(self) -> str:
        """The bound address, ``udp://HOST:PORT``, with the port the system chose for port 0."""
        return format_udp(self._open().getsockname())

    def fileno(self) -> int:
        """The socket's descriptor, for ``select``: readable when a datagram is waiting."""
        return self._open().fileno()

    def receive_drops(self) -> int | None:
        """Datagrams addressed to this socket that the system dropped since it opened, its
        receive buffer being full: the reader fell behind, the network lost nothing. Linux
        counts them per socket (the ``drops`` column of ``/proc/net/udp``); None where the
        system does not tell."""
        inode = str(os.fstat(self._open().fileno()).st_ino)
        for table in (_PROC_UDP, _PROC_UDP6):
            try:
                lines = table.read_text().splitlines()[1:]
            except OSError:
                continue
            for line in lines:
                columns = line.split()
                if len(columns) > _DROPS_COLUMN and columns[_INODE_COLUMN] == inode:
                    return int(columns[_DROPS_COLUMN])
        return None

    def _receive(self) -> tuple[bytes, Any] | None:
        """The next waiting datagram and its sender, None if none is waiting."""
        sock = self._open()
        while True:
            try:
                n, sender = sock.recvfrom_into(self._buffer)
            except BlockingIOError:
                return None
            except (ConnectionResetError, ConnectionRefusedError):
                # Some systems report an ICMP "port unreachable" of an earlier send here.
                continue
            except OSError as exc:
                raise LinkError(f"receiving on {self._local} failed: {exc}") from None
            return bytes(self._view[:n]), sender

    def _datagrams(self, counts: LinkStats | RigStats) -> Iterator[tuple[bytes, Any]]:
        """Every datagram waiting (at most :data:`MAX_DRAIN`, so that a flood cannot stall
        the loop) with its sender, each counted as received."""
        for _ in range(MAX_DRAIN):
            datagram = self._receive()
            if datagram is None:
                return
            counts.received += 1
            yield datagram

    def _send(self, data: bytes, target: Any) -> bool:
        try:
            self._open().sendto(data, target)
        except (BlockingIOError, ConnectionRefusedError):
            # A full send buffer or no listener: this packet is dropped; the next one
            # carries newer values anyway.
            return False
        except OSError as exc:
            raise LinkError(f"sending from {self._local} to {format_udp(target)} failed: {exc}") from None
        return True


@dataclass
class LinkStats:
    """What a :class:`DeviceLink` has counted.

    Every datagram read is ``received`` and exactly one of ``corrupt`` (refused by
    :meth:`SensorPacket.decode`), ``duplicate`` (the sequence number of one of the last
    :data:`RECENT_SEQUENCES` accepted), ``out_of_order`` (older, by sequence number, than
    the newest accepted) or ``accepted`` (newer than every one accepted before).
    ``late`` counts the accepted packets whose transit (PC time at the poll less the
    rig's stamp) exceeded the fastest transit of the last :data:`LATE_WINDOW_S` by more
    than ``stale_after_s``: they arrived already stale. ``resyncs`` counts the accepted
    packets taken as the first of a restarted sender (:data:`RESYNC_AFTER`). ``stale``
    counts the polls that accepted nothing while the newest accepted packet had arrived
    more than ``stale_after_s`` before (before any packet: since the first poll).
    Commands: ``sent``; ``unsent`` (no one to send to yet, or the socket could not take
    it); ``limited`` (sent with a value bounded by a limit); ``non_finite`` (sent with a
    NaN or infinite value set to 0).
    """

    received: int = 0
    accepted: int = 0
    corrupt: int = 0
    duplicate: int = 0
    out_of_order: int = 0
    late: int = 0
    resyncs: int = 0
    stale: int = 0
    sent: int = 0
    unsent: int = 0
    limited: int = 0
    non_finite: int = 0


class DeviceLink(_UdpEnd):
    """The PC's end of the link to a rig, bound to ``local`` and sending to ``remote`` (None:
    to the sender of the last accepted sensor packet).

    ``limits``: every command sent is clamped to them. ``stale_after_s`` [s]: the age at
    which the newest sensor packet is too old to use (the rate is 100 Hz to 1 kHz, so the
    default 0.05 s is 5 to 50 packets). On leaving the ``with`` block the link sends
    :data:`~bikesim.hil.protocol.FAILSAFE_COMMAND` if it knows where to.
    """

    def __init__(self, local: str, remote: str | None, limits: DeviceLimits,
                 stale_after_s: float = 0.05, option: str | None = None) -> None:
        super().__init__(local, remote, option)
        if not isinstance(limits, DeviceLimits):
            raise InputError("must be a DeviceLimits", field="limits", value=limits, has_value=True)
        if isinstance(stale_after_s, bool) or not isinstance(stale_after_s, int | float) \
                or not 0.0 < stale_after_s <= 60.0:
            raise InputError("must be a time in (0, 60] s", field="stale_after_s", value=stale_after_s,
                             has_value=True)
        self.limits = limits
        self.stale_after_s = float(stale_after_s)
        self._stale_ns = round(self.stale_after_s * 1e9)
        self.stats = LinkStats()
        self._seq = 0
        self._newest: int | None = None
        self._recent: deque[int] = deque(maxlen=RECENT_SEQUENCES)
        self._behind = 0
        self._accepted_at: int | None = None
        self._first_poll: int | None = None
        self._last_now = 0
        # (poll time, transit) with transits increasing: the head is the window's minimum.
        self._transits: deque[tuple[int, int]] = deque()

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 traceback: TracebackType | None) -> None:
        try:
            if self._socket is not None and (self._remote or self._sender) is not None:
                # Closing anyway: the rig's own watchdog covers a failsafe that is lost.
                with contextlib.suppress(BikesimError):
                    self.send(FAILSAFE_COMMAND, self._last_now)
        finally:
            self.close()

    @property
    def newest_seq(self) -> int | None:
        """The sequence number of the newest sensor packet accepted (None before any)."""
        return self._newest

    def poll(self, now_ns: int) -> SensorPacket | None:
        """Read every waiting datagram (at most :data:`MAX_DRAIN`) and return the newest sensor
        packet accepted by this call, None if it accepted none (:class:`LinkStats`)."""
        self._open()
        self._last_now = now_ns
        if self._first_poll is None:
            self._first_poll = now_ns
        newest: SensorPacket | None = None
        for data, sender in self._datagrams(self.stats):
            try:
                packet = SensorPacket.decode(data)
            except PacketError:
                self.stats.corrupt += 1
                continue
            if self._accept(packet, now_ns):
                newest = packet
                self._sender = sender
        if newest is None:
            since = self._first_poll if self._accepted_at is None else self._accepted_at
            if now_ns - since > self._stale_ns:
                self.stats.stale += 1
        return newest

    def _accept(self, packet: SensorPacket, now_ns: int) -> bool:
        seq = packet.seq
        if self._newest is not None:
            if seq in self._recent:
                self.stats.duplicate += 1
                return False
            if not newer(seq, self._newest):
                self._behind += 1
                if self._behind < RESYNC_AFTER:
                    self.stats.out_of_order += 1
                    return False
                # A run this long is a sender that started counting again (a reset
                # microcontroller), not reordering: follow it, and forget the old clock.
                self.stats.resyncs += 1
                self._recent.clear()
                self._transits.clear()
        self._behind = 0
        self._newest = seq
        self._recent.append(seq)
        self._accepted_at = now_ns
        self.stats.accepted += 1
        if self._is_late(now_ns - packet.stamp_ns, now_ns):
            self.stats.late += 1
        return True

    def _is_late(self, transit: int, now_ns: int) -> bool:
        # The rig's clock and the PC's are unrelated, so a transit is known only up to a
        # constant: what is measured is the delay beyond the fastest delivery of late.
        window = self._transits
        while window and window[-1][1] >= transit:
            window.pop()
        window.append((now_ns, transit))
        while window[0][0] < now_ns - round(LATE_WINDOW_S * 1e9):
            window.popleft()
        return transit - window[0][1] > self._stale_ns

    def send(self, command: CommandPacket, now_ns: int) -> bool:
        """Send ``command`` clamped to the limits, with the link's next sequence number and
        ``now_ns`` as its stamp; False if it was not sent (``remote`` is None and no sensor
        packet has been accepted yet, or the socket's buffer is full)."""
        self._open()
        self._last_now = now_ns
        target = self._remote if self._remote is not None else self._sender
        if target is None:
            self.stats.unsent += 1
            return False
        report = clamp_report(command, self.limits)
        data = replace(command, seq=self._seq, stamp_ns=now_ns).encode(self.limits)
        if not self._send(data, target):
            self.stats.unsent += 1
            return False
        self._seq = (self._seq + 1) % SEQ_MODULUS
        self.stats.sent += 1
        self.stats.limited += bool(report.limited)
        self.stats.non_finite += bool(report.non_finite)
        return True


@dataclass
class RigStats:
    """What a :class:`RigEndpoint` has counted: datagrams ``received``, of them ``corrupt``
    (refused by :meth:`CommandPacket.decode`), and sensor packets ``sent``."""

    received: int = 0
    corrupt: int = 0
    sent: int = 0


class RigEndpoint(_UdpEnd):
    """The rig's end of the link, bound to ``local``, sending sensor packets to ``remote``
    (None: to the sender of the last valid command)."""

    def __init__(self, local: str, remote: str | None = None, option: str | None = None) -> None:
        super().__init__(local, remote, option)
        self.stats = RigStats()

    @property
    def has_peer(self) -> bool:
        """Whether there is a PC to send to: a remote, or the sender of a valid command."""
        return (self._remote or self._sender) is not None

    def send_sensor(self, packet: SensorPacket) -> bool:
        """Send ``packet`` as it is (its own seq and stamp); False if the socket could not
        take it. With no remote and no command received yet there is no PC to send to: a
        :class:`LinkError`."""
        return self.send_bytes(packet.encode())

    def send_bytes(self, data: bytes) -> bool:
        """Send the datagram ``data`` as it is (a packet, or a fault injector's corrupted
        one) to the PC, counted as sent; False if the socket could not take it."""
        target = self._remote if self._remote is not None else self._sender
        if target is None:
            raise LinkError(f"{self._local} has no PC to send to: give remote, or receive a command first")
        sent = self._send(data, target)
        self.stats.sent += sent
        return sent

    def receive_commands(self, timeout_s: float = 0.0) -> list[CommandPacket]:
        """Read every waiting datagram, waiting up to ``timeout_s`` [s] for the first, and
        return the valid commands among them in the order they arrived."""
        sock = self._open()
        if timeout_s > 0.0:
            select.select([sock], [], [], timeout_s)
        commands: list[CommandPacket] = []
        for data, sender in self._datagrams(self.stats):
            try:
                commands.append(CommandPacket.decode(data))
            except PacketError:
                self.stats.corrupt += 1
                continue
            self._sender = sender
        return commands

    def receive_command(self, timeout_s: float = 0.0) -> CommandPacket | None:
        """Read every waiting datagram, waiting up to ``timeout_s`` [s] for the first, and
        return the last valid command among them (None if there was none)."""
        commands = self.receive_commands(timeout_s)
        return commands[-1] if commands else None
