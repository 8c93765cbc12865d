"""The rig's packets: round trips, the documented example, every corruption refused, and
clamping that holds for any command (hypothesis)."""

from __future__ import annotations

import math
import re
import struct
import zlib
from dataclasses import replace
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bikesim.errors import InputError
from bikesim.hil import protocol
from bikesim.hil.protocol import (
    COMMAND_SIZE,
    FLAG_FAILSAFE,
    FLOAT32_MAX,
    SENSOR_SIZE,
    STATUS_RIDER_PRESENT,
    CommandPacket,
    DeviceLimits,
    PacketError,
    SensorPacket,
    clamp,
    clamp_report,
)
from bikesim.rig.platform.settings import AriouiPlatformSettings, StewartPlatformSettings
from bikesim.rig.settings import RigSettings
from tests.conftest import ROOT

SPEC = ROOT / "docs" / "rig-protocol.md"
LIMITS = DeviceLimits(pedal_motor_torque_max=34.92, pedal_brake_torque_max=40.0, handlebar_torque_max=5.0,
                      platform_stroke=((-0.1, 0.1), (-0.09999999999999998, 0.09999999999999998),
                                       (-0.05, 0.15), (-0.2, 0.0)))
GENEROUS = DeviceLimits(pedal_motor_torque_max=1e6, pedal_brake_torque_max=1e6, handlebar_torque_max=1e6,
                        platform_stroke=((-1e6, 1e6),) * 6)

SENSOR_FLOATS = ("pedal_torque", "crank_angle", "handlebar_angle", "handlebar_rate", "front_brake",
                 "rear_brake", "throttle", "clutch")


def f32(x: float) -> float:
    value: float = struct.unpack("<f", struct.pack("<f", x))[0]
    return value


def with_crc(body: bytes) -> bytes:
    return body + struct.pack("<I", zlib.crc32(body))


finite32 = st.floats(min_value=-1e30, max_value=1e30, allow_nan=False)
any_float = st.floats(allow_nan=True, allow_infinity=True) | st.sampled_from(
    [math.nan, math.inf, -math.inf, 1e300, -1e300, 3.5e38, -0.0, 0.1, -0.1, 1e-45])

sensors = st.builds(
    SensorPacket, pedal_torque=finite32, crank_angle=finite32,
    flywheel_counts=st.integers(-(1 << 31), (1 << 31) - 1), handlebar_angle=finite32,
    handlebar_rate=finite32, front_brake=finite32, rear_brake=finite32, throttle=finite32,
    clutch=finite32, gear=st.integers(-128, 127), status=st.integers(0, 0xFFFF),
    seq=st.integers(0, (1 << 32) - 1), stamp_ns=st.integers(0, (1 << 64) - 1))

commands = st.builds(
    CommandPacket, pedal_motor_torque=any_float, pedal_brake_torque=any_float,
    handlebar_torque=any_float, platform_setpoints=st.tuples(*[any_float] * 6),
    flags=st.integers(0, 0xFFFF), seq=st.integers(0, (1 << 32) - 1),
    stamp_ns=st.integers(0, (1 << 64) - 1))

limits_strategy = st.builds(
    DeviceLimits, pedal_motor_torque_max=st.floats(0, 1e4), pedal_brake_torque_max=st.floats(0, 1e4),
    handlebar_torque_max=st.floats(0, 1e3),
    platform_stroke=st.lists(st.tuples(st.floats(-2, 0), st.floats(0, 2)), max_size=6).map(tuple))


def assert_inside(command: CommandPacket, limits: DeviceLimits) -> None:
    assert -limits.pedal_motor_torque_max <= command.pedal_motor_torque <= limits.pedal_motor_torque_max
    assert 0.0 <= command.pedal_brake_torque <= limits.pedal_brake_torque_max
    assert -limits.handlebar_torque_max <= command.handlebar_torque <= limits.handlebar_torque_max
    strokes = limits.platform_stroke + ((0.0, 0.0),) * (6 - len(limits.platform_stroke))
    for x, (lower, upper) in zip(command.platform_setpoints, strokes, strict=True):
        assert lower <= x <= upper
    assert command.flags & ~FLAG_FAILSAFE == 0


# --- layout and round trips -------------------------------------------------------------------

def test_sizes_are_the_documented_ones() -> None:
    assert (SENSOR_SIZE, COMMAND_SIZE, protocol.HEADER_SIZE) == (61, 64, 18)
    assert len(SensorPacket().encode()) == 61
    assert len(CommandPacket().encode(LIMITS)) == 64


@settings(max_examples=200, deadline=None)
@given(sensors)
def test_sensor_round_trip_is_exact_to_float32(packet: SensorPacket) -> None:
    decoded = SensorPacket.decode(packet.encode())
    rounded: dict[str, float] = {name: f32(getattr(packet, name)) for name in SENSOR_FLOATS}
    expected = replace(packet, **rounded)  # type: ignore[arg-type]
    assert decoded == expected


@settings(max_examples=200, deadline=None)
@given(st.builds(CommandPacket, pedal_motor_torque=st.floats(-1e5, 1e5),
                 pedal_brake_torque=st.floats(0, 1e5), handlebar_torque=st.floats(-1e5, 1e5),
                 platform_setpoints=st.tuples(*[st.floats(-1e5, 1e5)] * 6),
                 flags=st.sampled_from([0, FLAG_FAILSAFE]), sensor_seq=st.integers(0, (1 << 32) - 1),
                 seq=st.integers(0, (1 << 32) - 1), stamp_ns=st.integers(0, (1 << 64) - 1)))
def test_command_round_trip_is_exact_to_float32(command: CommandPacket) -> None:
    decoded = CommandPacket.decode(command.encode(GENEROUS))
    if command.failsafe:
        assert decoded == CommandPacket(flags=FLAG_FAILSAFE, sensor_seq=command.sensor_seq,
                                        seq=command.seq, stamp_ns=command.stamp_ns)
    else:
        assert decoded == replace(
            command, pedal_motor_torque=f32(command.pedal_motor_torque),
            pedal_brake_torque=f32(command.pedal_brake_torque),
            handlebar_torque=f32(command.handlebar_torque),
            platform_setpoints=tuple(f32(x) for x in command.platform_setpoints))


def test_short_setpoints_are_padded_with_home() -> None:
    command = CommandPacket(platform_setpoints=(0.01, -0.02, 0.03))
    assert command.platform_setpoints == (0.01, -0.02, 0.03, 0.0, 0.0, 0.0)
    with pytest.raises(PacketError, match="at most 6"):
        CommandPacket(platform_setpoints=(0.0,) * 7)


def test_out_of_range_integers_are_refused() -> None:
    with pytest.raises(PacketError, match="gear"):
        SensorPacket(gear=128)
    with pytest.raises(PacketError, match="seq"):
        SensorPacket(seq=1 << 32)
    with pytest.raises(PacketError, match="stamp_ns"):
        CommandPacket(stamp_ns=-1)
    with pytest.raises(PacketError, match="flags"):
        CommandPacket(flags=1 << 16)


def test_a_sensor_packet_the_pc_would_refuse_is_not_encoded() -> None:
    with pytest.raises(PacketError, match="non-finite throttle"):
        SensorPacket(throttle=math.nan).encode()
    with pytest.raises(PacketError, match=r"pedal_torque .* does not fit a float32"):
        SensorPacket(pedal_torque=1e39).encode()


# --- the worked example of docs/rig-protocol.md ---------------------------------------------------

def _documented_example(path: Path) -> bytes:
    text = path.read_text(encoding="utf-8")
    section = text.split("## Worked example", 1)[1]
    block = re.search(r"```text\n(.*?)```", section, re.DOTALL)
    assert block is not None
    return bytes.fromhex(block.group(1).replace("\n", " "))


def test_the_documented_hex_example_decodes_to_the_documented_values() -> None:
    data = _documented_example(SPEC)
    assert len(data) == 61
    packet = SensorPacket.decode(data)
    assert packet == SensorPacket(
        pedal_torque=12.5, crank_angle=1.5, flywheel_counts=4096, handlebar_angle=-0.125,
        handlebar_rate=0.25, front_brake=0.25, rear_brake=0.5, throttle=0.0, clutch=0.0, gear=3,
        status=STATUS_RIDER_PRESENT, seq=42, stamp_ns=1_000_000_000)
    assert packet.rider_present and not packet.emergency_stop
    assert packet.encode() == data
    assert zlib.crc32(data[:57]) == 0x74A9AC46 == int.from_bytes(data[57:], "little")


def test_the_crc_is_crc32_iso_hdlc() -> None:
    assert zlib.crc32(b"123456789") == 0xCBF43926  # the check value the spec quotes


# --- corruption ---------------------------------------------------------------------------------

SENSOR_BYTES = SensorPacket(pedal_torque=3.0, gear=2, seq=7, stamp_ns=123).encode()
COMMAND_BYTES = CommandPacket(pedal_motor_torque=1.0, platform_setpoints=(0.01,), seq=9,
                              stamp_ns=456).encode(LIMITS)


def _flip(data: bytes, bit: int) -> bytes:
    corrupted = bytearray(data)
    corrupted[bit // 8] ^= 1 << (bit % 8)
    return bytes(corrupted)


@settings(max_examples=300, deadline=None)
@given(st.integers(0, SENSOR_SIZE * 8 - 1))
def test_any_flipped_bit_of_a_sensor_packet_is_a_bad_crc(bit: int) -> None:
    with pytest.raises(PacketError, match="bad CRC"):
        SensorPacket.decode(_flip(SENSOR_BYTES, bit))


@settings(max_examples=300, deadline=None)
@given(st.integers(0, COMMAND_SIZE * 8 - 1))
def test_any_flipped_bit_of_a_command_packet_is_a_bad_crc(bit: int) -> None:
    with pytest.raises(PacketError, match="bad CRC"):
        CommandPacket.decode(_flip(COMMAND_BYTES, bit))


def test_every_truncation_and_an_extra_byte_are_the_wrong_length() -> None:
    for n in range(SENSOR_SIZE):
        with pytest.raises(PacketError, match=f"wrong length: {n} bytes, a sensor packet is 61"):
            SensorPacket.decode(SENSOR_BYTES[:n])
    for n in range(COMMAND_SIZE):
        with pytest.raises(PacketError, match=f"wrong length: {n} bytes, a command packet is 64"):
            CommandPacket.decode(COMMAND_BYTES[:n])
    with pytest.raises(PacketError, match="wrong length: 62 bytes"):
        SensorPacket.decode(SENSOR_BYTES + b"\0")


def test_another_version_is_unsupported_even_with_another_length() -> None:
    body = bytearray(SENSOR_BYTES[:-4])
    body[4:6] = (2).to_bytes(2, "little")
    with pytest.raises(PacketError, match=r"unsupported protocol version 2 .*speaks version 1"):
        SensorPacket.decode(with_crc(bytes(body)))
    with pytest.raises(PacketError, match="unsupported protocol version 2"):
        SensorPacket.decode(with_crc(bytes(body) + b"\0" * 8))


def test_a_valid_packet_of_the_right_version_and_wrong_length_is_refused() -> None:
    with pytest.raises(PacketError, match="wrong length: 65 bytes, a sensor packet of version 1 is 61"):
        SensorPacket.decode(with_crc(SENSOR_BYTES[:-4] + b"\0" * 4))


def test_wrong_magic_is_named_and_the_other_kind_recognised() -> None:
    with pytest.raises(PacketError, match=r"wrong magic b'XKS1', a sensor packet starts with b'BKS1'"):
        SensorPacket.decode(with_crc(b"XKS1" + SENSOR_BYTES[4:-4]))
    with pytest.raises(PacketError, match=r"wrong magic b'BKC1' \(a command packet\)"):
        SensorPacket.decode(with_crc(b"BKC1" + SENSOR_BYTES[4:-4]))
    with pytest.raises(PacketError, match=r"wrong magic b'BKS1' \(a sensor packet\)"):
        CommandPacket.decode(with_crc(b"BKS1" + COMMAND_BYTES[4:-4]))


@pytest.mark.parametrize("index", range(len(SENSOR_FLOATS)))
@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_a_non_finite_sensor_value_is_refused_by_name(index: int, bad: float) -> None:
    offsets = [18, 22, 30, 34, 38, 42, 46, 50]  # the float32 fields of the layout table
    body = bytearray(SENSOR_BYTES[:-4])
    body[offsets[index]:offsets[index] + 4] = struct.pack("<f", bad)
    with pytest.raises(PacketError, match=f"non-finite {SENSOR_FLOATS[index]} in a sensor packet"):
        SensorPacket.decode(with_crc(bytes(body)))


def test_a_non_finite_command_value_is_refused_by_name() -> None:
    body = bytearray(COMMAND_BYTES[:-4])
    body[30 + 4 * 5:30 + 4 * 6] = struct.pack("<f", math.nan)
    with pytest.raises(PacketError, match=r"non-finite platform_setpoints\[5\] in a command packet"):
        CommandPacket.decode(with_crc(bytes(body)))


def test_packet_errors_are_bikesim_errors() -> None:
    from bikesim.errors import BikesimError

    assert issubclass(PacketError, BikesimError)


# --- limits and clamping ------------------------------------------------------------------------

def test_clamp_bounds_each_field_and_zeroes_what_is_not_finite() -> None:
    command = CommandPacket(pedal_motor_torque=-100.0, pedal_brake_torque=-3.0, handlebar_torque=math.nan,
                            platform_setpoints=(1.0, -1.0, math.inf, 0.02, 0.5, -0.5), flags=0xFFFE)
    clamped = clamp(command, LIMITS)
    assert clamped.pedal_motor_torque == f32(-34.92)  # -34.92 rounds to nearest inside
    assert clamped.pedal_brake_torque == 0.0
    assert clamped.handlebar_torque == 0.0
    assert clamped.platform_setpoints[0] < 0.1 < f32(0.1)  # rounded toward 0, not to nearest
    assert clamped.platform_setpoints[1] > -0.09999999999999998
    assert clamped.platform_setpoints[2:] == (0.0, 0.0, 0.0, 0.0)
    assert clamped.flags == 0
    report = clamp_report(command, LIMITS)
    assert report.limited == ("pedal_motor_torque", "pedal_brake_torque", "platform_setpoints[0]",
                              "platform_setpoints[1]", "platform_setpoints[3]", "platform_setpoints[4]",
                              "platform_setpoints[5]")
    assert report.non_finite == ("handlebar_torque", "platform_setpoints[2]")
    assert clamp_report(CommandPacket(pedal_motor_torque=1.0), LIMITS) == protocol.ClampReport((), ())


def test_failsafe_is_sent_as_zeros_with_the_flag() -> None:
    command = CommandPacket(pedal_motor_torque=10.0, handlebar_torque=2.0, platform_setpoints=(0.05,),
                            flags=FLAG_FAILSAFE | 0x80, seq=3, stamp_ns=4)
    assert clamp(command, LIMITS) == CommandPacket(flags=FLAG_FAILSAFE, seq=3, stamp_ns=4)


@settings(max_examples=300, deadline=None)
@given(commands, limits_strategy)
def test_any_encoded_command_decodes_inside_every_limit(command: CommandPacket, limits: DeviceLimits) -> None:
    decoded = CommandPacket.decode(command.encode(limits))
    assert_inside(decoded, limits)
    assert decoded == clamp(command, limits)  # the clamped values are float32 already
    assert (decoded.seq, decoded.stamp_ns) == (command.seq, command.stamp_ns)


def test_the_command_layout_is_packed_in_one_place_only() -> None:
    sources = [p.read_text(encoding="utf-8") for p in (ROOT / "bikesim" / "hil").glob("*.py")]
    assert sum(text.count("_COMMAND.pack") for text in sources) == 1
    with pytest.raises(TypeError):
        CommandPacket().encode()  # type: ignore[call-arg]


@pytest.mark.parametrize(("changes", "field"), [
    ({"pedal_motor_torque_max": -1.0}, "pedal_motor_torque_max"),
    ({"pedal_brake_torque_max": math.nan}, "pedal_brake_torque_max"),
    ({"handlebar_torque_max": math.inf}, "handlebar_torque_max"),
    ({"handlebar_torque_max": FLOAT32_MAX * 2}, "handlebar_torque_max"),
    ({"platform_stroke": ((0.1, 0.2),)}, "platform_stroke[0]"),
    ({"platform_stroke": ((-0.1, math.nan),)}, "platform_stroke[0]"),
    ({"platform_stroke": ((-0.1, 0.1),) * 7}, "platform_stroke"),
])
def test_bad_limits_are_refused_by_field(changes: dict[str, object], field: str) -> None:
    with pytest.raises(InputError, match=re.escape(field)):
        DeviceLimits(**changes)  # type: ignore[arg-type]


@pytest.mark.parametrize(("pedal", "handlebar", "expected"), [
    # Hank: the drag servo's Kt·i_max = 0.9 N·m/A · 10 A; the handlebar is a passive spring.
    ("flywheel_drag", "passive_spring", (9.0, 0.0, 0.0)),
    # SJTU: the generator only resists, 65 N·m at the pedal; the bar motor 9 N·m (Yin & Yin 2007).
    ("motor_generator", "dc_motor", (0.0, 65.0, 9.0)),
    # KAIST: servo 0.6·15 A through a 4:1 belt at 97 %; MR brake 40 N·m; MR clutch 5 N·m.
    ("servo_brake", "mr_clutch", (0.6 * 15.0 * 4.0 * 0.97, 40.0, 5.0)),
])
def test_limits_from_the_rig_settings(pedal: str, handlebar: str,
                                      expected: tuple[float, float, float]) -> None:
    rig = RigSettings.model_validate({"pedal": {"unit": pedal}, "handlebar": {"unit": handlebar}})
    limits = DeviceLimits.from_rig(rig)
    got = (limits.pedal_motor_torque_max, limits.pedal_brake_torque_max, limits.handlebar_torque_max)
    assert got == pytest.approx(expected, rel=1e-12)
    assert limits.platform_stroke == ()


def test_limits_follow_a_torque_override_and_the_platform() -> None:
    rig = RigSettings.model_validate({"pedal": {"unit": "servo_brake", "torque_limit": 25.0}})
    stewart = DeviceLimits.from_rig(rig, StewartPlatformSettings(kind="stewart").to_config())
    assert stewart.pedal_brake_torque_max == 25.0
    assert stewart.handlebar_torque_max == 0.0  # no handlebar unit: nothing may be commanded
    # KAIST2001: a 0.20 m stroke centred on home.
    assert [x for pair in stewart.platform_stroke for x in pair] == pytest.approx([-0.1, 0.1] * 6)
    arioui = DeviceLimits.from_rig(RigSettings(), AriouiPlatformSettings(kind="arioui_3dof").to_config())
    assert arioui.platform_stroke == ((-0.2, 0.2), (-0.2, 0.2), (-0.18, 0.18))
    clamped = CommandPacket.decode(CommandPacket(platform_setpoints=(9.0,) * 6).encode(arioui))
    assert 0.18 - 1e-7 < clamped.platform_setpoints[2] <= 0.18
    assert clamped.platform_setpoints[3:] == (0.0, 0.0, 0.0)
