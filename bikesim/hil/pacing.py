"""Pacing the lockstep loop to the wall clock, and measuring how well it keeps time.

Tick ``k`` is due at ``t0 + k·dt`` on the monotonic clock: due times are computed from
the start, never from the previous tick, so lateness never accumulates into drift. The
pacer sleeps while the due time is more than ``spin`` away (the OS wakes a sleeper up to
about a millisecond late) and spins for the last part, which costs one core while it
waits but starts the tick within microseconds.

In a trial the master paces every tick at which a component steps; it skips the others
(nothing would happen in them) and so sleeps through them.

While it paces, the pacer keeps two things from stopping the loop: the garbage
collector (a full collection takes milliseconds; it runs before the start and not again
until :meth:`Pacer.finish`, while reference counting still frees nearly everything) and
the other processes of the machine (the pacing thread asks for real-time scheduling,
``SCHED_FIFO``, where the system allows it; elsewhere it runs as before and says so in
:attr:`Pacer.priority`).

A tick *overruns* when its work is not done by the time the next tick is due: the loop
then starts the next tick late. Overruns are counted, and every tick's lateness (start
minus due time) is kept, so a run reports its p50, p99 and maximum and nothing is
silently absorbed.
"""

from __future__ import annotations

import gc
import os
import time
from array import array
from dataclasses import dataclass

import numpy as np

from bikesim.record.channels import ChannelSpec, object_schema
from bikesim.record.recorder import BusChannel


@dataclass(frozen=True, slots=True)
class TimingSummary:
    """How a paced run kept time: ticks paced, overruns, and the tick lateness [s] at the
    50th and 99th percentile and its maximum."""

    ticks: int
    overruns: int
    lateness_p50: float
    lateness_p99: float
    lateness_max: float

    @property
    def overrun_share(self) -> float:
        """Overruns per tick [-]."""
        return self.overruns / self.ticks if self.ticks else 0.0


@dataclass(frozen=True, slots=True)
class TimingWindow:
    """The ticks paced since the previous window: how many, how many overran, and their
    mean and largest lateness [s] (the ``/hil/timing`` message)."""

    ticks: int
    overruns: int
    lateness_mean: float
    lateness_max: float


REALTIME_PRIORITY = 50
"""The ``SCHED_FIFO`` priority of a pacing thread (1–99): above every normal process,
below the kernel's own real-time threads (interrupt handlers run at 50 too on a
PREEMPT_RT kernel, which still share by round robin)."""


def raise_priority(priority: int = REALTIME_PRIORITY) -> tuple[str, tuple[int, os.sched_param] | None]:
    """Put the calling thread under ``SCHED_FIFO`` at ``priority``; what it got (for the
    record), and the policy to give back to :func:`restore_priority` (None: nothing
    changed)."""
    if not hasattr(os, "sched_setscheduler"):
        return "normal (no real-time scheduling on this system)", None
    previous = (os.sched_getscheduler(0), os.sched_getparam(0))
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except OSError as exc:
        return f"normal (SCHED_FIFO refused: {exc.strerror or exc})", None
    return f"SCHED_FIFO {priority}", previous


def restore_priority(previous: tuple[int, os.sched_param] | None) -> None:
    """Give the calling thread back the scheduling :func:`raise_priority` took from it."""
    if previous is not None:
        os.sched_setscheduler(0, *previous)


class Pacer:
    """Paces ticks of ``dt`` [s]: :meth:`start` once, then :meth:`wait` before each tick,
    and :meth:`finish` at the end.

    ``spin`` [s]: how long before a due time the pacer stops sleeping and spins.
    ``realtime_priority``: ask for ``SCHED_FIFO`` while pacing (see the module).
    """

    def __init__(self, dt: float, *, spin: float = 0.0008, realtime_priority: bool = True) -> None:
        if not dt > 0:
            raise ValueError(f"dt must be > 0, not {dt}")
        self.dt_ns = round(dt * 1e9)
        self.spin_ns = round(spin * 1e9)
        self.realtime_priority = realtime_priority
        self.priority = "normal"
        """How the pacing thread was scheduled (set by :meth:`start`)."""
        self._restore: tuple[int, os.sched_param] | None = None
        self._collecting = False
        self._lateness = array("q")
        self._overruns = 0
        self._window_start = 0
        self._window_overruns = 0
        self._t0 = 0

    def start(self) -> None:
        """Tick 0 is due now; from here until :meth:`finish` the garbage collector waits and
        the thread runs at real-time priority if allowed."""
        if self.realtime_priority:
            self.priority, self._restore = raise_priority()
        self._collecting = gc.isenabled()
        gc.collect()
        gc.disable()
        self._t0 = time.monotonic_ns()
        self._lateness = array("q")
        self._overruns = 0
        self._window_start = 0
        self._window_overruns = 0

    def wait(self, tick: int) -> int:
        """Wait until tick ``tick`` is due; returns how late it starts [ns].

        Called after tick ``tick − 1``'s work: if that work ran past this due time, the
        previous tick overran."""
        due = self._t0 + tick * self.dt_ns
        now = time.monotonic_ns()
        if now > due and tick > 0:
            self._overruns += 1
            self._window_overruns += 1
        elif due - now > self.spin_ns:
            time.sleep((due - now - self.spin_ns) / 1e9)
        while (now := time.monotonic_ns()) < due:
            pass
        late = now - due
        self._lateness.append(late)
        return late

    def finish(self) -> None:
        """Pacing is over: the thread's scheduling and the garbage collector as before."""
        if self._collecting:
            gc.enable()
            self._collecting = False
        restore_priority(self._restore)
        self._restore = None

    @property
    def t0_ns(self) -> int:
        """When tick 0 was due [ns, ``time.monotonic_ns()``] (0 before :meth:`start`)."""
        return self._t0

    @property
    def ticks(self) -> int:
        """Ticks paced so far."""
        return len(self._lateness)

    @property
    def overruns(self) -> int:
        """Overruns so far."""
        return self._overruns

    @property
    def last_lateness_ns(self) -> int:
        """The latest tick's lateness [ns] (0 before the first)."""
        return self._lateness[-1] if self._lateness else 0

    def summary(self) -> TimingSummary:
        """The run so far."""
        late = np.frombuffer(self._lateness, dtype=np.int64) / 1e9 if self._lateness else np.zeros(1)
        return TimingSummary(len(self._lateness), self._overruns,
                             float(np.percentile(late, 50)), float(np.percentile(late, 99)),
                             float(late.max()))

    def window(self) -> TimingWindow:
        """The ticks since the last window (the first: since the start), then a new window."""
        recent = self._lateness[self._window_start:]
        self._window_start = len(self._lateness)
        overruns, self._window_overruns = self._window_overruns, 0
        if not recent:
            return TimingWindow(0, overruns, 0.0, 0.0)
        return TimingWindow(len(recent), overruns, sum(recent) / len(recent) / 1e9, max(recent) / 1e9)


HIL_TIMING = ChannelSpec("/hil/timing", "bikesim.HilTiming", object_schema("bikesim.HilTiming", {
    "ticks": {"type": "integer", "minimum": 0, "description": "ticks paced since the last message"},
    "overruns": {"type": "integer", "minimum": 0,
                 "description": "of those, ticks whose work ran past the next tick's due time"},
    "lateness_mean": {"type": "number", "minimum": 0,
                      "description": "mean start of a tick after its due time [s]"},
    "lateness_max": {"type": "number", "minimum": 0, "description": "the largest [s]"},
}))


def timing_channel(pacer: Pacer) -> BusChannel:
    """``/hil/timing``: one :class:`TimingWindow` per logging period."""
    def sample() -> tuple[int, int, float, float]:
        w = pacer.window()
        return (w.ticks, w.overruns, w.lateness_mean, w.lateness_max)
    return BusChannel(HIL_TIMING, ("ticks", "overruns", "lateness_mean", "lateness_max"),
                      source=sample)


def paced_floor(dt: float, ticks: int, *, spin: float = 0.0008) -> TimingSummary:
    """An empty loop paced like a trial: the lateness this machine gives with no work at
    all, against which a real-time trial's is judged."""
    pacer = Pacer(dt, spin=spin)
    pacer.start()
    try:
        for tick in range(ticks):
            pacer.wait(tick)
    finally:
        pacer.finish()
    return pacer.summary()
