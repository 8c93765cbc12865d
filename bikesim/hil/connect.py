"""A session's connection to its rig: opened once, answered before any trial starts.

The PC binds a free local port and sends failsafe commands to the rig's address until a
sensor packet comes back (the rig learns where the PC is from the first command it
receives). An address that cannot be parsed, resolved or bound, or a rig that does not
answer within ``answer_within`` seconds, is an :class:`~bikesim.errors.InputError`: the
session stops with one line and exit code 2 before any trial has started.
"""

from __future__ import annotations

import math
import select
import time
from types import TracebackType
from typing import Self

from bikesim.errors import InputError
from bikesim.hil.component import LinkRider, RiderWiring
from bikesim.hil.link import DeviceLink, parse_udp
from bikesim.hil.protocol import FAILSAFE_COMMAND, DeviceLimits
from bikesim.rig.settings import LinkSettings

HELLO_PERIOD_S = 0.02
"""s between the failsafe commands that call the rig while waiting for its answer."""


class RigConnection:
    """The link to the rig at ``address`` (``udp://HOST:PORT``, the command line's ``--rig``,
    which its errors name) for a whole session, every command clamped to ``limits``; use it
    in a ``with`` block."""

    def __init__(self, address: str, settings: LinkSettings, limits: DeviceLimits, *,
                 answer_within: float = 2.0, rehearsal: bool = False) -> None:
        host, _ = parse_udp(address, "--rig")
        self.address = address
        self.settings = settings
        self.rehearsal = rehearsal
        self.answer_within = answer_within
        local = "udp://[::]:0" if ":" in host else "udp://0.0.0.0:0"
        self.link = DeviceLink(local, address, limits, stale_after_s=settings.watchdog,
                               option="--rig")

    def __enter__(self) -> Self:
        self.link.__enter__()
        try:
            self._await_rig()
        except BaseException:
            self.link.close()
            raise
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 traceback: TracebackType | None) -> None:
        self.link.__exit__(exc_type, exc, traceback)

    def _await_rig(self) -> None:
        link = self.link
        deadline = time.monotonic() + self.answer_within
        while time.monotonic() < deadline:
            link.send(FAILSAFE_COMMAND, time.monotonic_ns())
            select.select([link.fileno()], [], [], HELLO_PERIOD_S)
            if link.poll(time.monotonic_ns()) is not None:
                return
        raise InputError(f"no rig answers there: no valid sensor packet within "
                         f"{self.answer_within:g} s (is the rig or `bikesim virtual-rig` running, "
                         "and the address right?)", field="--rig", value=self.address,
                         has_value=True)

    def rider(self, wiring: RiderWiring, period_s: float) -> LinkRider:
        """The trial's rider component: this link, stepped every ``period_s`` [s]."""
        return LinkRider(self.link, self.settings, period_s, wiring, self.address,
                         rehearsal=self.rehearsal)


def rehearsal_link(settings: LinkSettings, watchdog_ms: float) -> LinkSettings:
    """``settings`` with the watchdog of a rehearsal, ``watchdog_ms`` [ms] (``bikesim run
    --rehearsal-watchdog-ms``), within the limits of ``rig.link.watchdog``: two packet periods
    to 1 s.

    A loaded machine (a shared or a slow PC) can stall a process for longer than the
    experiment's 50 ms, and the failsafe then ends the trial as a rig gone silent would. A
    rehearsal on such a machine may wait longer without changing the experiment, whose
    resolved file and plan hash stay as they are; each trial's summary records the watchdog
    used (``rig_link.watchdog``, ``rig_link.rehearsal_watchdog``)."""
    low = 2.0 / settings.rate_hz
    if not (math.isfinite(watchdog_ms) and low <= watchdog_ms / 1e3 <= 1.0):
        raise InputError(f"must be from {low * 1e3:g} ms (two packet periods at rig.link.rate_hz "
                         f"{settings.rate_hz}) to 1000 ms", field="--rehearsal-watchdog-ms",
                         value=watchdog_ms, has_value=True)
    return settings.model_copy(update={"watchdog": watchdog_ms / 1e3})
