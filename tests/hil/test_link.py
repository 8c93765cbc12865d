"""The device link over real UDP on loopback: what it accepts and counts, what it sends, and
the addresses it refuses."""

from __future__ import annotations

import math
import select
import socket
import time
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bikesim.errors import InputError
from bikesim.hil.link import (
    RESYNC_AFTER,
    DeviceLink,
    LinkError,
    RigEndpoint,
    newer,
    parse_udp,
)
from bikesim.hil.protocol import (
    FLAG_FAILSAFE,
    CommandPacket,
    SensorPacket,
    clamp,
)
from tests.hil.test_protocol import LIMITS, assert_inside, commands

ANY = "udp://127.0.0.1:0"
S = 1_000_000_000  # ns


@pytest.fixture
def pair() -> Iterator[tuple[DeviceLink, RigEndpoint]]:
    """A link that replies to whoever sends to it, and a rig that sends to the link."""
    with DeviceLink(ANY, None, LIMITS) as link, RigEndpoint(ANY, link.local_address) as rig:
        yield link, rig


def poll_all(link: DeviceLink, received: int, now_ns: int) -> SensorPacket | None:
    """Poll until ``received`` datagrams have been read in all; the last packet returned."""
    deadline = time.monotonic() + 2.0
    last = None
    while link.stats.received < received and time.monotonic() < deadline:
        select.select([link.fileno()], [], [], 0.1)
        got = link.poll(now_ns)
        last = got if got is not None else last
    assert link.stats.received == received
    return last


def sensor(seq: int, stamp_ns: int = 0, **values: float) -> SensorPacket:
    return SensorPacket(seq=seq, stamp_ns=stamp_ns, **values)  # type: ignore[arg-type]


def counts(link: DeviceLink) -> dict[str, int]:
    stats = link.stats
    return {name: getattr(stats, name) for name in ("received", "accepted", "corrupt", "duplicate",
                                                     "out_of_order", "late", "resyncs", "stale")}


# --- receiving ----------------------------------------------------------------------------------

def test_in_order_packets_are_all_accepted_and_the_newest_returned(
        pair: tuple[DeviceLink, RigEndpoint]) -> None:
    link, rig = pair
    for seq in range(5):
        rig.send_sensor(sensor(seq, seq * 1_000_000, pedal_torque=float(seq)))
    newest = poll_all(link, 5, S)
    assert newest == sensor(4, 4_000_000, pedal_torque=4.0)
    assert counts(link) == dict(received=5, accepted=5, corrupt=0, duplicate=0, out_of_order=0, late=0,
                                resyncs=0, stale=0)
    assert link.poll(S) is None  # nothing new, and not stale yet


def test_duplicate_out_of_order_and_corrupt_are_counted_and_the_newest_valid_returned(
        pair: tuple[DeviceLink, RigEndpoint]) -> None:
    link, rig = pair
    stray = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    host, port = parse_udp(link.local_address)
    try:
        rig.send_sensor(sensor(10))
        rig.send_sensor(sensor(11))
        rig.send_sensor(sensor(11))  # duplicate of the newest
        rig.send_sensor(sensor(9))  # out of order: older than the newest, never accepted
        corrupt = bytearray(sensor(13).encode())
        corrupt[20] ^= 0x04
        stray.sendto(bytes(corrupt), (host, port))
        rig.send_sensor(sensor(12, pedal_torque=7.0))
        rig.send_sensor(sensor(10))  # duplicate of an older accepted one: a duplicate only
        newest = poll_all(link, 7, S)
    finally:
        stray.close()
    assert newest == sensor(12, pedal_torque=7.0)
    assert counts(link) == dict(received=7, accepted=3, corrupt=1, duplicate=2, out_of_order=1, late=0,
                                resyncs=0, stale=0)


def test_sequence_numbers_wrap_around(pair: tuple[DeviceLink, RigEndpoint]) -> None:
    link, rig = pair
    rig.send_sensor(sensor(2**32 - 2))
    assert poll_all(link, 1, S) == sensor(2**32 - 2)
    rig.send_sensor(sensor(1))  # three on, past the wrap
    assert poll_all(link, 2, S) == sensor(1)
    rig.send_sensor(sensor(2**32 - 1))  # one before 1: arrived late
    rig.send_sensor(sensor(2**32 - 2))  # already accepted
    assert poll_all(link, 4, S) is None
    assert (link.stats.accepted, link.stats.out_of_order, link.stats.duplicate) == (2, 1, 1)


def test_serial_number_arithmetic() -> None:
    assert newer(1, 2**32 - 2) and not newer(2**32 - 2, 1)
    assert newer(0, 2**32 - 1) and newer(2**31 - 1, 0)
    assert not newer(5, 5)
    assert not newer(2**31, 0) and not newer(0, 2**31)  # exactly half way: neither


def test_staleness_is_counted_per_poll_once_the_newest_is_too_old(
        pair: tuple[DeviceLink, RigEndpoint]) -> None:
    link, rig = pair  # stale_after_s = 0.05
    assert link.poll(0) is None
    assert link.poll(50_000_000) is None  # not more than 0.05 s since the first poll
    assert link.stats.stale == 0
    assert link.poll(50_000_001) is None
    assert link.stats.stale == 1  # the rig has said nothing in 0.05 s: starving
    rig.send_sensor(sensor(0))
    assert poll_all(link, 1, S) == sensor(0)
    for now in (S + 10_000_000, S + 50_000_000):
        assert link.poll(now) is None
    assert link.stats.stale == 1
    for now in (S + 60_000_000, S + 70_000_000, S + 80_000_000):
        assert link.poll(now) is None
    assert link.stats.stale == 4
    rig.send_sensor(sensor(1))
    assert poll_all(link, 2, S + 90_000_000) == sensor(1)
    assert link.stats.stale == 4  # a poll that accepts a packet is never stale


def test_a_packet_delayed_beyond_the_stale_bound_is_late_but_used(
        pair: tuple[DeviceLink, RigEndpoint]) -> None:
    link, rig = pair
    # Transits (PC poll time − rig stamp) of 1 s, 1.099 s and 1.001 s: only the second exceeds
    # the fastest by more than 0.05 s. The clocks' offset (here 1 s) does not matter.
    for seq, stamp, now in ((0, 0, S), (1, 1_000_000, S + 100_000_000), (2, 100_000_000, S + 101_000_000)):
        rig.send_sensor(sensor(seq, stamp))
        assert poll_all(link, seq + 1, now) == sensor(seq, stamp)
    assert (link.stats.accepted, link.stats.late) == (3, 1)


def test_a_restarted_rig_is_followed_after_a_run_of_old_sequence_numbers(
        pair: tuple[DeviceLink, RigEndpoint]) -> None:
    link, rig = pair
    rig.send_sensor(sensor(100_000, 500 * S))
    poll_all(link, 1, S)
    for seq in range(RESYNC_AFTER):  # the microcontroller reset: counting from 0 again
        rig.send_sensor(sensor(seq, seq * 1_000_000))
    assert poll_all(link, 1 + RESYNC_AFTER, S + 20_000_000) == sensor(RESYNC_AFTER - 1,
                                                                     (RESYNC_AFTER - 1) * 1_000_000)
    rig.send_sensor(sensor(RESYNC_AFTER, RESYNC_AFTER * 1_000_000))
    assert poll_all(link, 2 + RESYNC_AFTER, S + 21_000_000) is not None
    assert counts(link) == dict(received=2 + RESYNC_AFTER, accepted=3, corrupt=0, duplicate=0,
                                out_of_order=RESYNC_AFTER - 1, late=0, resyncs=1, stale=0)


@pytest.mark.skipif(not Path("/proc/net/udp").exists(), reason="the system does not count drops per socket")
def test_what_a_full_receive_buffer_dropped_is_counted_as_the_system_dropped_it(
        pair: tuple[DeviceLink, RigEndpoint]) -> None:
    link, rig = pair
    assert link.receive_drops() == 0
    # A buffer far smaller than the flood, which nobody reads until it is over.
    link._open().setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    flood = 500
    sent = sum(bool(rig.send_sensor(sensor(seq))) for seq in range(flood))
    time.sleep(0.1)
    while link.poll(S) is not None:
        pass
    drops = link.receive_drops()
    assert drops is not None and drops > 0
    assert link.stats.received + drops == sent == flood


# --- sending ------------------------------------------------------------------------------------

def test_the_link_replies_to_the_rig_and_numbers_its_commands(pair: tuple[DeviceLink, RigEndpoint]) -> None:
    link, rig = pair
    assert not link.send(CommandPacket(handlebar_torque=1.0), 0)  # nobody has spoken yet
    assert (link.stats.sent, link.stats.unsent) == (0, 1)
    rig.send_sensor(sensor(0))
    poll_all(link, 1, S)
    for k in range(3):
        assert link.send(CommandPacket(handlebar_torque=0.5 * k), S + k)
        got = rig.receive_command(timeout_s=2.0)
        assert got == CommandPacket(handlebar_torque=0.5 * k, seq=k, stamp_ns=S + k)
    assert (link.stats.sent, link.stats.limited, link.stats.non_finite) == (3, 0, 0)
    assert link.send(CommandPacket(handlebar_torque=math.nan, pedal_brake_torque=-1.0), S + 3)
    assert rig.receive_command(timeout_s=2.0) == CommandPacket(seq=3, stamp_ns=S + 3)
    assert (link.stats.sent, link.stats.limited, link.stats.non_finite) == (4, 1, 1)


def test_the_bytes_on_the_wire_are_the_clamped_encoding() -> None:
    receiver = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    receiver.bind(("127.0.0.1", 0))
    receiver.settimeout(2.0)
    try:
        address = f"udp://127.0.0.1:{receiver.getsockname()[1]}"
        command = CommandPacket(pedal_motor_torque=1e9, platform_setpoints=(-3.0, 0.02, math.inf))
        with DeviceLink(ANY, address, LIMITS) as link:
            link.send(command, 77)
            data = receiver.recv(100)
            assert data == replace(command, seq=0, stamp_ns=77).encode(LIMITS)
            assert CommandPacket.decode(data) == clamp(replace(command, stamp_ns=77), LIMITS)
        # Leaving the block sends the failsafe.
        assert CommandPacket.decode(receiver.recv(100)) == CommandPacket(flags=FLAG_FAILSAFE, seq=1,
                                                                         stamp_ns=77)
    finally:
        receiver.close()


@pytest.fixture(scope="module")
def sending_pair() -> Iterator[tuple[DeviceLink, RigEndpoint]]:
    with RigEndpoint(ANY) as rig, DeviceLink(ANY, rig.local_address, LIMITS) as link:
        yield link, rig


@settings(max_examples=200, deadline=None)
@given(command=commands, now_ns=st.integers(0, 2**63))
def test_no_command_outside_the_limits_ever_leaves_the_link(
        sending_pair: tuple[DeviceLink, RigEndpoint], command: CommandPacket, now_ns: int) -> None:
    link, rig = sending_pair
    seq = link.stats.sent
    assert link.send(command, now_ns)
    received = rig.receive_command(timeout_s=2.0)
    assert received is not None
    assert_inside(received, LIMITS)
    assert received == clamp(replace(command, seq=seq % 2**32, stamp_ns=now_ns), LIMITS)
    assert rig.stats.corrupt == 0


def test_the_rig_counts_corrupt_commands() -> None:
    with RigEndpoint(ANY) as rig:
        host, port = parse_udp(rig.local_address)
        sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            good = CommandPacket(pedal_brake_torque=2.0, seq=5).encode(LIMITS)
            sender.sendto(good[:-1] + bytes([good[-1] ^ 1]), (host, port))
            sender.sendto(SensorPacket().encode(), (host, port))
            sender.sendto(good, (host, port))
            deadline = time.monotonic() + 2.0
            last = None
            while rig.stats.received < 3 and time.monotonic() < deadline:
                last = rig.receive_command(timeout_s=0.1) or last
        finally:
            sender.close()
        assert last == CommandPacket(pedal_brake_torque=2.0, seq=5)
        assert (rig.stats.received, rig.stats.corrupt) == (3, 2)


# --- addresses ----------------------------------------------------------------------------------

@pytest.mark.parametrize("address", [
    "", "127.0.0.1:5000", "udp://127.0.0.1", "udp://:5000", "udp://127.0.0.1:", "udp://127.0.0.1:abc",
    "udp://127.0.0.1:70000", "udp://127.0.0.1:123456", "tcp://127.0.0.1:5000", "udp://127.0.0.1:5000/x",
    "udp:// 127.0.0.1:5000", "udp://127.0.0.1:5000 ", "UDP://127.0.0.1:5000", "udp://::1:5000",
])
def test_a_malformed_address_is_one_line_naming_it(address: str) -> None:
    with pytest.raises(InputError) as caught:
        parse_udp(address)
    message = str(caught.value)
    assert repr(address) in message and "\n" not in message
    with pytest.raises(InputError, match=r"udp://HOST:PORT|out of range"):
        DeviceLink(address, None, LIMITS)
    with pytest.raises(InputError):
        DeviceLink(ANY, address, LIMITS)


def test_good_addresses() -> None:
    assert parse_udp("udp://127.0.0.1:0") == ("127.0.0.1", 0)
    assert parse_udp("udp://rig-1.lab.local:65535") == ("rig-1.lab.local", 65535)
    assert parse_udp("udp://[::1]:9000") == ("::1", 9000)


def test_a_port_already_bound_is_an_input_error_naming_the_address() -> None:
    taken = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    taken.bind(("127.0.0.1", 0))
    try:
        address = f"udp://127.0.0.1:{taken.getsockname()[1]}"
        link = DeviceLink(address, None, LIMITS)
        with pytest.raises(InputError) as caught, link:
            pass
        message = str(caught.value)
        assert message.startswith(f"{address!r}: cannot bind: ") and "\n" not in message
        assert "in use" in message.lower()  # the system's reason
    finally:
        taken.close()


def test_the_link_reports_the_port_it_was_given_and_refuses_use_when_closed() -> None:
    link = DeviceLink(ANY, None, LIMITS)
    with pytest.raises(LinkError, match="not open"):
        link.poll(0)
    with link:
        host, port = parse_udp(link.local_address)
        assert host == "127.0.0.1" and 0 < port < 65536
    with pytest.raises(LinkError, match="not open"):
        link.send(CommandPacket(), 0)


def test_bad_link_settings_are_refused() -> None:
    with pytest.raises(InputError, match="stale_after_s"):
        DeviceLink(ANY, None, LIMITS, stale_after_s=0.0)
    with pytest.raises(InputError, match="port 0"):
        DeviceLink(ANY, "udp://127.0.0.1:0", LIMITS)
    with pytest.raises(InputError, match="limits"):
        DeviceLink(ANY, None, {"pedal_motor_torque_max": 1.0})  # type: ignore[arg-type]
