"""The virtual rig: a rig's firmware and the rider on it, in a process of its own, speaking
the same UDP protocol as the hardware (``docs/rig-protocol.md``).

It waits for the PC's first command (which tells it where the PC is), then sends a
sensor packet every ``1 / rig.link.rate_hz`` seconds: the rider's controls from a
:class:`~bikesim.hil.script.RiderScript`, measured as the rig's sensors report them
(float32). The script's clock starts at the first command without the failsafe flag (a
trial's first tick) and stops at the next failsafe command (the trial's end); in between
trials the rider waits with the script's first controls. Commands are received as they
arrive, and a command naming the sensor packet it answers (``sensor_seq``) times the
round trip: from the sensor packet leaving the rig to its answer arriving.

Faults, for rehearsals and tests (:class:`Faults`): packet loss, a constant delay,
corruption (one flipped bit), going silent some seconds into a trial, and a sensor stuck
at a value from some time on. Loss and corruption are drawn from a seeded generator.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import os
import re
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections import deque
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Final, TextIO

import numpy as np
import orjson

from bikesim.errors import InputError
from bikesim.hil.link import RigEndpoint
from bikesim.hil.pacing import REALTIME_PRIORITY, raise_priority, restore_priority
from bikesim.hil.protocol import SEQ_MODULUS, STATUS_RIDER_PRESENT, CommandPacket, SensorPacket
from bikesim.hil.script import RiderScript
from bikesim.rig.settings import LinkSettings

STUCK_FIELDS: Final = ("pedal_torque", "handlebar_angle", "handlebar_rate", "front_brake", "rear_brake")
"""The sensors :class:`StuckSensor` can hold."""

_ROUND_TRIPS_KEPT = 4096  # sensor packets awaiting their answer; older ones are forgotten
_STUCK = re.compile(r"([a-z_]+)=([^@]+)@(.+)")


@dataclass(frozen=True)
class StuckSensor:
    """A sensor that reads ``value`` from ``after`` [s] into every trial on."""

    name: str
    value: float
    after: float

    @classmethod
    def parse(cls, text: str) -> StuckSensor:
        """``NAME=VALUE@SECONDS``, e.g. ``handlebar_angle=1.4@2``."""
        match = _STUCK.fullmatch(text.strip())
        if match is None:
            raise InputError("expected NAME=VALUE@SECONDS, e.g. handlebar_angle=1.4@2",
                             field="--stuck", value=text, has_value=True)
        name = match.group(1)
        if name not in STUCK_FIELDS:
            raise InputError(f"not a sensor; one of {', '.join(STUCK_FIELDS)}", field="--stuck",
                             value=name, has_value=True)
        try:
            value, after = float(match.group(2)), float(match.group(3))
        except ValueError:
            raise InputError("VALUE and SECONDS must be numbers", field="--stuck", value=text,
                             has_value=True) from None
        if not (math.isfinite(value) and math.isfinite(after) and after >= 0):
            raise InputError("VALUE must be finite and SECONDS ≥ 0", field="--stuck", value=text,
                             has_value=True)
        return cls(name, value, after)


@dataclass(frozen=True)
class Faults:
    """What the virtual rig does wrong on purpose.

    loss: the probability that a sensor packet is not sent [0..1); delay [s]: added to
    every sensor packet; corrupt: the probability that a sent packet has one bit flipped;
    silent_after [s]: into each trial, the rig stops sending (None: never); stuck: a sensor
    held at a value; seed: of the generator drawing loss and corruption.
    """

    loss: float = 0.0
    delay: float = 0.0
    corrupt: float = 0.0
    silent_after: float | None = None
    stuck: StuckSensor | None = None
    seed: int = 0

    def __post_init__(self) -> None:
        for name, low, high in (("loss", 0.0, 0.99), ("corrupt", 0.0, 1.0), ("delay", 0.0, 1.0)):
            value = getattr(self, name)
            if not low <= value <= high:
                raise InputError(f"must be from {low:g} to {high:g}", field=f"--{name}", value=value,
                                 has_value=True)
        if self.silent_after is not None and not self.silent_after >= 0:
            raise InputError("must be ≥ 0 s", field="--silent-after", value=self.silent_after,
                             has_value=True)
        if self.seed < 0:  # numpy's generators take no negative seed
            raise InputError("must be ≥ 0", field="--seed", value=self.seed, has_value=True)


@dataclass
class VirtualRigStats:
    """What the virtual rig did: sensor packets ``sent`` (corrupted ones included) and
    ``unsent`` (numbered, but refused by its socket's full send buffer),
    ``dropped`` by the loss fault, ``corrupted``, ``withheld`` while silent; ``commands``
    received (``failsafe`` of them with the failsafe flag) and ``corrupt_commands`` refused;
    ``trials`` begun; the rig loop's ``priority``; ``send_late_max_ns``, the latest a sensor
    packet left after its due time [ns] (the rig's own timing); ``dropped_seqs``, the
    sequence numbers the loss fault withheld; and the round trips [ns], sensor packet sent
    to its answer received."""

    sent: int = 0
    unsent: int = 0
    dropped: int = 0
    corrupted: int = 0
    withheld: int = 0
    commands: int = 0
    failsafe: int = 0
    corrupt_commands: int = 0
    trials: int = 0
    priority: str = "normal"
    send_late_max_ns: int = 0
    dropped_seqs: list[int] = field(default_factory=list)
    round_trips_ns: list[int] = field(default_factory=list)

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready: the counts and the round trip's p50, p99 and max [µs]."""
        fields = dataclasses.asdict(self)
        del fields["round_trips_ns"]
        trips = np.array(self.round_trips_ns, dtype=float) / 1e3
        fields["round_trips"] = int(trips.size)
        for name, q in (("p50", 50), ("p99", 99)):
            fields[f"round_trip_{name}_us"] = float(np.percentile(trips, q)) if trips.size else None
        fields["round_trip_max_us"] = float(trips.max()) if trips.size else None
        return fields


class VirtualRig:
    """A rig on ``listen`` (``udp://HOST:PORT``) whose rider follows ``script``.

    ``command_log``: a file receiving one JSON line per command received (the rig's clock
    ``t`` [s] since its start, the command's fields), for checking what reached the rig.
    """

    def __init__(self, listen: str, settings: LinkSettings, script: RiderScript,
                 faults: Faults = Faults(), command_log: Path | None = None) -> None:
        self.endpoint = RigEndpoint(listen, option="--listen")
        self.settings = settings
        self.script = script
        self.faults = faults
        self.command_log = command_log
        self.stats = VirtualRigStats()
        self._rng = np.random.default_rng(faults.seed)
        self._running = False
        self._t0 = 0
        self._start = 0
        self._seq = 0
        self._sent_at: dict[int, int] = {}
        self._awaiting: deque[int] = deque()
        self._delayed: deque[tuple[int, bytes]] = deque()
        self._log: TextIO | None = None

    def run(self, *, duration: float | None = None, stop: threading.Event | None = None,
            ready: Callable[[str], None] | None = None) -> VirtualRigStats:
        """Serve until ``duration`` [s] has passed or ``stop`` is set; ``ready`` is called with
        the bound address (the port chosen for port 0) once the rig listens."""
        stop = stop if stop is not None else threading.Event()
        period = round(1e9 / self.settings.rate_hz)
        delay = round(self.faults.delay * 1e9)
        # A rig's firmware owns its microcontroller. The virtual one asks for real-time
        # scheduling, so that the rest of the machine does not hold up its packets, just
        # below the PC's loop, so that it never holds up the loop it stands in for hardware to.
        self.stats.priority, previous = raise_priority(REALTIME_PRIORITY - 10)
        try:
            self._serve(stop, period, delay, duration, ready)
        finally:
            restore_priority(previous)
        return self.stats

    def _serve(self, stop: threading.Event, period: int, delay: int, duration: float | None,
               ready: Callable[[str], None] | None) -> None:
        with self.endpoint as end, self._open_log():
            if ready is not None:
                ready(end.local_address)
            self._start = time.monotonic_ns()
            end_at = math.inf if duration is None else self._start + duration * 1e9
            next_send = self._start
            while not stop.is_set() and time.monotonic_ns() < end_at:
                self._receive_until(min(next_send, self._delayed[0][0] if self._delayed else next_send))
                now = time.monotonic_ns()
                while self._delayed and self._delayed[0][0] <= now:
                    self._send(self._delayed.popleft()[1])
                if now >= next_send:
                    self.stats.send_late_max_ns = max(self.stats.send_late_max_ns, now - next_send)
                    self._sense(now, delay)
                    # Due times follow the start, so that the rate does not drift; after a
                    # stall the rig skips what it missed rather than sending a burst.
                    next_send += period
                    if next_send <= now:
                        next_send = now + period

    @contextlib.contextmanager
    def _open_log(self) -> Iterator[None]:
        if self.command_log is None:
            yield
            return
        with self.command_log.open("w", encoding="utf-8") as log:
            self._log = log
            try:
                yield
            finally:
                self._log = None

    def _receive_until(self, due: int) -> None:
        """Handle commands as they arrive until ``due`` [ns]."""
        end = self.endpoint
        while True:
            now = time.monotonic_ns()
            if now >= due:
                break
            commands = end.receive_commands((due - now) / 1e9)
            arrived = time.monotonic_ns()
            for command in commands:
                self._on_command(command, arrived)
        self.stats.corrupt_commands = end.stats.corrupt

    def _on_command(self, command: CommandPacket, arrived: int) -> None:
        stats = self.stats
        stats.commands += 1
        if command.failsafe:
            stats.failsafe += 1
            self._running = False
        elif not self._running:
            self._running = True
            self._t0 = arrived
            stats.trials += 1
        # A failsafe command answers no sensor packet: its sensor_seq says nothing.
        sent = None if command.failsafe else self._sent_at.pop(command.sensor_seq, None)
        if sent is not None:
            stats.round_trips_ns.append(arrived - sent)
        if self._log is not None:
            record = {"t": (arrived - self._start) / 1e9, **dataclasses.asdict(command)}
            self._log.write(orjson.dumps(record).decode() + "\n")

    def _sense(self, now: int, delay: int) -> None:
        end = self.endpoint
        if not end.has_peer:
            return  # no PC has called yet
        faults = self.faults
        t = (now - self._t0) / 1e9 if self._running else 0.0
        if self._running and faults.silent_after is not None and t >= faults.silent_after:
            self.stats.withheld += 1
            return
        c = self.script.at(t)
        packet = SensorPacket(pedal_torque=c.pedal_torque, handlebar_angle=c.handlebar_angle,
                              handlebar_rate=c.handlebar_rate, front_brake=c.front_brake,
                              rear_brake=c.rear_brake, gear=1, status=STATUS_RIDER_PRESENT,
                              seq=self._seq, stamp_ns=now - self._start)
        stuck = faults.stuck
        if stuck is not None and self._running and t >= stuck.after:
            held: dict[str, Any] = {stuck.name: stuck.value}
            packet = dataclasses.replace(packet, **held)
        self._seq = (self._seq + 1) % SEQ_MODULUS
        if self._rng.random() < faults.loss:
            self.stats.dropped += 1
            self.stats.dropped_seqs.append(packet.seq)
            return
        data = packet.encode()
        if faults.corrupt and self._rng.random() < faults.corrupt:
            bit = int(self._rng.integers(0, len(data) * 8))
            flipped = bytearray(data)
            flipped[bit // 8] ^= 1 << (bit % 8)
            data = bytes(flipped)
            self.stats.corrupted += 1
        else:
            self._sent_at[packet.seq] = now
            self._awaiting.append(packet.seq)
            if len(self._awaiting) > _ROUND_TRIPS_KEPT:
                self._sent_at.pop(self._awaiting.popleft(), None)
        if delay:
            self._delayed.append((now + delay, data))
        else:
            self._send(data)

    def _send(self, data: bytes) -> None:
        sent = self.endpoint.send_bytes(data)
        self.stats.sent += sent
        self.stats.unsent += not sent


def write_stats(stats: VirtualRigStats, path: Path) -> None:
    """``stats`` as JSON in ``path``, written atomically (a reader never sees half a file)."""
    temporary = path.with_name(path.name + ".partial")
    temporary.write_bytes(orjson.dumps(stats.as_dict(), option=orjson.OPT_INDENT_2))
    os.replace(temporary, path)


def stop_on_signals(stop: threading.Event) -> None:
    """SIGTERM and SIGINT set ``stop``: the rig finishes its loop and reports."""
    for number in (signal.SIGTERM, signal.SIGINT):
        signal.signal(number, lambda *_: stop.set())


@dataclass
class RigProcess:
    """A ``bikesim virtual-rig`` running in a process of its own (:func:`spawn`): its
    address; once stopped, what it counted and every command it received."""

    address: str
    stats_file: Path
    log_file: Path
    stats: dict[str, Any] = field(default_factory=dict)
    commands: list[dict[str, Any]] = field(default_factory=list)


@contextlib.contextmanager
def spawn(folder: Path, rig: Path, *args: str) -> Iterator[RigProcess]:
    """Run ``bikesim virtual-rig --rig RIG ARGS`` on a free loopback port, its statistics
    and command log in a new folder inside ``folder`` (the rig never overwrites a file, and
    one ``folder`` may see several rigs); stopped with SIGTERM on leaving, then read back."""
    own = Path(tempfile.mkdtemp(prefix="virtual-rig-", dir=folder))
    stats, log = own / "rig-stats.json", own / "rig-commands.jsonl"
    process = subprocess.Popen(
        [sys.executable, "-m", "bikesim", "virtual-rig", "--listen", "udp://127.0.0.1:0",
         "--rig", str(rig), "--stats", str(stats), "--log", str(log), *args],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert process.stdout is not None
    line = process.stdout.readline()  # "virtual rig listening on udp://127.0.0.1:PORT ..."
    found = re.search(r"udp://[0-9.]+:[0-9]+", line)
    if found is None:
        process.kill()
        raise RuntimeError(f"the virtual rig did not start: {line}{process.communicate()[1]}")
    running = RigProcess(found.group(0), stats, log)
    try:
        yield running
    finally:
        process.send_signal(signal.SIGTERM)
        _, err = process.communicate(timeout=20)
        if process.returncode != 0:
            raise RuntimeError(f"the virtual rig failed: {err}")
        running.stats = orjson.loads(stats.read_bytes())
        running.commands = [orjson.loads(line) for line in log.read_text().splitlines()]
