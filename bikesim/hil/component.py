"""A participant's controls in the lockstep loop: from a rig over the device link, or from
a script.

:class:`LinkRider` takes the synthetic rider's place in a real-time trial. Every tick it
polls the :class:`~bikesim.hil.link.DeviceLink`; for each new sensor packet it puts the
measured controls on the bus (the pedal torque, each brake lever times
``rig.link.brake_force_max``, and for a leaning bicycle the bar's angle, rate and
acceleration, which steer the model by angle) and answers with one command computed from
the state the loop has reached: the pedal unit's resistance, the model's required steer
torque for the handlebar, the platform's actuator positions. The command names the
sensor packet it answers (``sensor_seq``), so the rig can time the round trip.

Failsafe: no valid sensor packet for ``rig.link.watchdog`` (default 50 ms), a sensor value
no rig can produce (a bar beyond its stops, a pedal torque beyond any rider's, a lever
outside 0..1) or the rig's emergency stop raise :class:`FailsafeError`, which ends the
trial ``aborted`` with the reason; the link then commands zero torque at once and
:meth:`LinkRider.home` brings the platform home along its limited return. The rider
controls are held, never extrapolated, between packets.

:class:`ScriptedRider` puts a :class:`~bikesim.hil.script.RiderScript` on the bus through
the same mapping, for a simulated trial that the virtual rig can be compared with.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any, Final

import numpy as np
import numpy.typing as npt

from bikesim.errors import BikesimError
from bikesim.foundation.signal_names import (
    BIKE_SPEED,
    BIKE_STEER_TORQUE_REQUIRED,
    PLATFORM_ACTUATOR_POSITION,
    RIDER_FRONT_BRAKE_FORCE,
    RIDER_LEAN_TORQUE,
    RIDER_PEDAL_TORQUE,
    RIDER_REAR_BRAKE_FORCE,
    RIDER_STEER_ACCEL,
    RIDER_STEER_ANGLE,
    RIDER_STEER_RATE,
    RIDER_UPRIGHT_SUPPORT,
    Signal,
)
from bikesim.hil.link import DeviceLink
from bikesim.hil.pacing import Pacer
from bikesim.hil.protocol import FLAG_FAILSAFE, SEQ_MODULUS, CommandPacket, SensorPacket
from bikesim.hil.script import RiderControls, RiderScript
from bikesim.rig.settings import LinkSettings
from bikesim.sim.component import Component, TrialContext
from bikesim.sim.signals import SignalBus

PEDAL_AND_BRAKES: Final = (RIDER_PEDAL_TORQUE, RIDER_FRONT_BRAKE_FORCE, RIDER_REAR_BRAKE_FORCE)
STEER_BY_ANGLE: Final = (RIDER_STEER_ANGLE, RIDER_STEER_RATE, RIDER_STEER_ACCEL,
                          RIDER_LEAN_TORQUE, RIDER_UPRIGHT_SUPPORT)
LEVER_TOLERANCE: Final = 0.02
"""How far outside 0..1 a brake lever may read before it is taken as a failed sensor (a
potentiometer's offset and noise)."""


class FailsafeError(BikesimError):
    """The device link's failsafe ended the trial: the message says why."""


@dataclass(frozen=True)
class RiderWiring:
    """What the trial's vehicle and platform offer a participant's controls.

    steers: the vehicle is a leaning bicycle steered by the bar's angle
    (:data:`STEER_BY_ANGLE`), held up by the rider's foot below ``upright_below`` [m/s] (no
    one balances a bicycle by steering at walking pace; the synthetic rider's engage
    speed) and otherwise free, with no lean torque; renders_steer: it publishes
    ``bike.steer_torque_required`` [N·m], which the handlebar renders; platform: a motion
    platform publishes ``platform.actuator_position`` [m]; resistance: the road resistance
    [N] at a speed [m/s], which the pedal unit's brake renders (None: the rig renders none),
    and newton_metres_per_newton: the lever from the road to the brake's shaft.
    """

    steers: bool
    renders_steer: bool
    platform: bool
    upright_below: float = 0.0
    resistance: Callable[[float], float] | None = None
    newton_metres_per_newton: float = 0.0


def _write_controls(bus: SignalBus, controls: RiderControls, steer_accel: float,
                    settings: LinkSettings, wiring: RiderWiring, speed: float) -> None:
    """The controls on the bus; ``speed`` [m/s], the bicycle's, says whether the rider's
    foot still holds it up."""
    bus[RIDER_PEDAL_TORQUE] = controls.pedal_torque
    bus[RIDER_FRONT_BRAKE_FORCE] = controls.front_brake * settings.brake_force_max
    bus[RIDER_REAR_BRAKE_FORCE] = controls.rear_brake * settings.brake_force_max
    if wiring.steers:
        bus[RIDER_STEER_ANGLE] = controls.handlebar_angle
        bus[RIDER_STEER_RATE] = controls.handlebar_rate
        bus[RIDER_STEER_ACCEL] = steer_accel
        bus[RIDER_LEAN_TORQUE] = 0.0
        bus[RIDER_UPRIGHT_SUPPORT] = speed < wiring.upright_below


def _signals(wiring: RiderWiring) -> tuple[Signal, ...]:
    return (*PEDAL_AND_BRAKES, *(STEER_BY_ANGLE if wiring.steers else ()))


def _bike_speed(bus: SignalBus, wiring: RiderWiring) -> float:
    """The speed [m/s] the controls need: the bicycle's when it leans, else none."""
    return float(bus[BIKE_SPEED]) if wiring.steers else 0.0


def _reads(wiring: RiderWiring) -> tuple[Signal, ...]:
    return (BIKE_SPEED,) if wiring.steers else ()


class ScriptedRider(Component):
    """A :class:`~bikesim.hil.script.RiderScript` on the bus every ``period_s`` [s], levers
    turned into brake forces by ``settings`` as :class:`LinkRider` does."""

    role = "rider"
    name = "scripted_rider"

    def __init__(self, script: RiderScript, settings: LinkSettings, period_s: float,
                 wiring: RiderWiring) -> None:
        super().__init__(period_s)
        self.script = script
        self.settings = settings
        self.wiring = wiring
        self.writes = _signals(wiring)
        self.reads = _reads(wiring)

    def start(self, ctx: TrialContext) -> None:
        self.bus = ctx.bus
        self.dt = ctx.clock.dt
        self._rate = 0.0
        _write_controls(self.bus, self.script.at(0.0), 0.0, self.settings, self.wiring, 0.0)

    def step(self, tick: int) -> None:
        # The controls at the start of the tick, held over it, as a sensor packet is.
        controls = self.script.at(tick * self.dt)
        accel = (controls.handlebar_rate - self._rate) / self.dt
        self._rate = controls.handlebar_rate
        _write_controls(self.bus, controls, accel, self.settings, self.wiring,
                        _bike_speed(self.bus, self.wiring))


def sensor_problem(packet: SensorPacket, settings: LinkSettings) -> str | None:
    """Why ``packet`` cannot come from a working rig with a rider on it (None if it can)."""
    if packet.emergency_stop:
        return "the rig's emergency stop is pressed"
    if abs(packet.handlebar_angle) > settings.steer_stop:
        return (f"handlebar angle {packet.handlebar_angle:.3f} rad is beyond the bar's stops "
                f"(±{settings.steer_stop:g} rad)")
    if abs(packet.pedal_torque) > settings.pedal_torque_max:
        return (f"pedal torque {packet.pedal_torque:.1f} N·m is beyond any rider's "
                f"({settings.pedal_torque_max:g} N·m)")
    for name in ("front_brake", "rear_brake"):
        lever = getattr(packet, name)
        if not -LEVER_TOLERANCE <= lever <= 1.0 + LEVER_TOLERANCE:
            return f"{name} lever {lever:.3f} is outside 0..1"
    return None


class LinkRider(Component):
    """The rig's measured controls on the bus, every ``period_s`` [s] (the master's tick: a
    packet is used at the first tick after it arrives), and a command back for each.

    ``link``: an open :class:`~bikesim.hil.link.DeviceLink` whose peer has answered;
    ``settings``: the experiment's ``rig.link``; ``address``: the rig's, for messages;
    ``rehearsal``: ``settings.watchdog`` is a rehearsal's, not the experiment's
    (:func:`bikesim.hil.connect.rehearsal_link`), as the trial's summary records.
    """

    role = "rider"
    name = "rig_link"

    def __init__(self, link: DeviceLink, settings: LinkSettings, period_s: float,
                 wiring: RiderWiring, address: str, *, rehearsal: bool = False) -> None:
        super().__init__(period_s)
        self.link = link
        self.settings = settings
        self.rehearsal = rehearsal
        self.wiring = wiring
        self.address = address
        self.writes = _signals(wiring)
        # A bar that cannot make torque (a passive spring) is sent none.
        self._renders = wiring.renders_steer and link.limits.handlebar_torque_max > 0.0
        self.reads = tuple(dict.fromkeys(
            (*_reads(wiring), *((BIKE_SPEED,) if wiring.resistance is not None else ()),
             *((BIKE_STEER_TORQUE_REQUIRED,) if self._renders else ()),
             *((PLATFORM_ACTUATOR_POSITION,) if wiring.platform else ()))))
        self._watchdog_ns = round(settings.watchdog * 1e9)
        self.failsafe_reason: str | None = None
        self.failsafe_after_s: float | None = None

    def start(self, ctx: TrialContext) -> None:
        self.bus = ctx.bus
        self._previous: SensorPacket | None = None
        self.failsafe_reason = None
        self.failsafe_after_s = None
        _write_controls(self.bus, RiderControls(0.0, 0.0, 0.0, 0.0, 0.0), 0.0, self.settings,
                        self.wiring, 0.0)
        # What arrived between trials is old news, not this trial's: drain all of it (a poll
        # reads at most MAX_DRAIN datagrams), so that the trial's first packet is a fresh one.
        now = time.monotonic_ns()
        for _ in range(64):  # a rig flooding the link cannot hold the trial's start for long
            if self.link.poll(now) is None:
                break
            now = time.monotonic_ns()
        # Every packet the trial accepts comes after this one, in the trial's counts.
        self._seq_before: int | None = self.link.newest_seq
        self._seq_newest: int | None = None
        self._stats_at_start = asdict(self.link.stats)
        self._drops_at_start = self.link.receive_drops()
        self._drops_at_end: int | None = None
        self._valid_at = now

    def _failsafe(self, reason: str, now: int) -> FailsafeError:
        self.failsafe_reason = reason
        self.failsafe_after_s = (now - self._valid_at) / 1e9
        return FailsafeError(reason)

    def step(self, tick: int) -> None:
        now = time.monotonic_ns()
        packet = self.link.poll(now)
        if packet is None:
            if now - self._valid_at > self._watchdog_ns:
                raise self._failsafe(
                    f"no valid sensor packet from the rig at {self.address} for "
                    f"{(now - self._valid_at) / 1e6:.0f} ms (watchdog {self.settings.watchdog * 1e3:g} ms)",
                    now)
            return
        problem = sensor_problem(packet, self.settings)
        if problem is not None:
            raise self._failsafe(problem, now)
        self._valid_at = now
        self._seq_newest = packet.seq
        previous = self._previous
        accel = 0.0
        if previous is not None and packet.stamp_ns > previous.stamp_ns:
            accel = ((packet.handlebar_rate - previous.handlebar_rate)
                     / ((packet.stamp_ns - previous.stamp_ns) / 1e9))
        self._previous = packet
        controls = RiderControls(packet.pedal_torque, packet.front_brake, packet.rear_brake,
                                 packet.handlebar_angle, packet.handlebar_rate)
        _write_controls(self.bus, controls, accel, self.settings, self.wiring,
                        _bike_speed(self.bus, self.wiring))
        self.link.send(self._answer(packet.seq), now)

    @property
    def _answered(self) -> int:
        """The sensor packet the trial's last command answered (0 before any)."""
        return 0 if self._seq_newest is None else self._seq_newest

    def _answer(self, sensor_seq: int) -> CommandPacket:
        bus = self.bus
        wiring = self.wiring
        brake = (0.0 if wiring.resistance is None
                 else wiring.resistance(bus[BIKE_SPEED]) * wiring.newton_metres_per_newton)
        return CommandPacket(
            pedal_brake_torque=brake,
            handlebar_torque=bus[BIKE_STEER_TORQUE_REQUIRED] if self._renders else 0.0,
            platform_setpoints=tuple(bus[PLATFORM_ACTUATOR_POSITION]) if wiring.platform else (),
            sensor_seq=sensor_seq)

    def finish(self, ctx: TrialContext, end_tick: int) -> None:
        # The buffer's drops are the trial's up to its last tick: after it, nothing reads the
        # rig's packets until the next trial, and a full buffer then is no loss of the trial's.
        self._drops_at_end = self.link.receive_drops()
        # Torques off at once, whatever ended the trial; the platform stays where it is until
        # home() brings it back along its limited return.
        held = (tuple(self.bus[PLATFORM_ACTUATOR_POSITION]) if self.wiring.platform else ())
        self.link.send(CommandPacket(platform_setpoints=held, sensor_seq=self._answered),
                       time.monotonic_ns())
        if self.failsafe_reason is not None:
            ctx.events.record("link_failsafe", ctx.clock.stamp_ns(end_tick),
                              reason=self.failsafe_reason,
                              since_last_valid=self.failsafe_after_s)

    def home(self, positions: npt.NDArray[np.float64] | None, period_s: float) -> None:
        """Send the platform's return home, one row of actuator positions [m] every
        ``period_s`` [s] at zero torque, then the failsafe command."""
        if positions is not None:
            pacer = Pacer(period_s)
            pacer.start()
            try:
                for k, row in enumerate(positions):
                    pacer.wait(k)
                    self.link.send(CommandPacket(platform_setpoints=tuple(row.tolist()),
                                                 sensor_seq=self._answered), time.monotonic_ns())
            finally:
                pacer.finish()
        self.link.send(CommandPacket(flags=FLAG_FAILSAFE, sensor_seq=self._answered),
                       time.monotonic_ns())

    def measures(self) -> dict[str, Any]:
        """The trial's watchdog [s] (and whether it was a rehearsal's) and link counts
        (:class:`~bikesim.hil.link.LinkStats`, this trial only);
        ``first_seq`` and ``last_seq``, the sequence numbers the rig gave its packets from
        the first after the last one accepted before the trial to the newest the trial used;
        and ``lost``: those of them never received, with ``loss_share`` of those sent;
        ``overflowed``: the datagrams the PC's own receive buffer dropped in the trial (up to
        its last tick), this loop having fallen behind (None where the system does not count
        them), which a loss on the wire is not."""
        now = asdict(self.link.stats)
        counts = {name: now[name] - self._stats_at_start[name] for name in now}
        before, newest = self._seq_before, self._seq_newest
        first = None if newest is None else (0 if before is None else (before + 1) % SEQ_MODULUS)
        sent_by_rig = 0 if first is None or newest is None else (newest - first) % SEQ_MODULUS + 1
        # A corrupt packet was sent and arrived; an out-of-order one arrived, but late.
        lost = max(0, sent_by_rig - counts["accepted"] - counts["out_of_order"] - counts["corrupt"])
        drops, drops_before = self._drops_at_end, self._drops_at_start
        overflowed = None if drops is None or drops_before is None else drops - drops_before
        return {"rig": self.address, "rate_hz": self.settings.rate_hz,
                "watchdog": self.settings.watchdog, "rehearsal_watchdog": self.rehearsal, **counts,
                "first_seq": first, "last_seq": newest, "lost": lost,
                "loss_share": lost / sent_by_rig if sent_by_rig else 0.0, "overflowed": overflowed,
                "failsafe": self.failsafe_reason}

