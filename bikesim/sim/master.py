"""The lockstep master: one owner of time, components in a fixed order."""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Final, Protocol

from bikesim.errors import InputError
from bikesim.sim.component import ROLE_ORDER, Component, TrialContext
from bikesim.sim.events import EventQueue

PACE_CHECK_S: Final = 0.005
"""How often a paced run (``pace``) catches up with the wall clock [s of simulated time]:
finer than a display's frame, so that what the loop sends a view comes at its own pace and
not in bursts (a display period of 17 ticks makes a hyperperiod of seconds)."""


class TickPacer(Protocol):
    """What paces a real-time run (:class:`bikesim.hil.pacing.Pacer`)."""

    def start(self) -> None: ...

    def wait(self, tick: int) -> int: ...

    def finish(self) -> None: ...


@dataclass(frozen=True, slots=True)
class RunResult:
    """How the loop ended: the first tick not simulated and any error caught."""

    end_tick: int
    error: BaseException | None


class Master:
    """Steps components at integer multiples of the base step, in role order.

    Tick ``k`` takes the trial from ``t_k`` to ``t_{k+1}``. It first fires the
    scheduled actions due at ``k``, then steps, in role order, every component
    whose period ``P`` divides ``k + 1``; each brings its state to ``t_{k+1}``,
    so after the tick every component that stepped agrees on the time. The
    loop stops after the first tick at which the phase machine is terminal, or
    at ``max_ticks``.

    A component that is :attr:`~bikesim.sim.component.Component.resting` is
    stepped only where an input may have changed: at ticks where a writer of one
    of its reads earlier in role order steps, or one later in role order and not
    resting itself stepped the tick before, and at ticks where a scheduled action
    fired. Ticks at which
    nothing steps and no action is due are skipped. No result changes: every
    skipped step would have been a no-op.

    *Quiet runs*: consecutive ticks at which only a vehicle that
    :attr:`~bikesim.sim.component.Component.advances_quietly` and its one watcher
    (:attr:`~bikesim.sim.component.Component.watches_quietly`) step, with no action due,
    are advanced by the vehicle in one compiled call, which ends before any tick at which
    the watcher has something to do (:class:`~bikesim.sim.component.QuietLimits`); that
    tick is stepped as usual. The vehicle does the same arithmetic in the same order as its
    steps would, so nothing changes but the calls saved. Not in a run paced tick by tick.
    """

    uses_quiet_runs = True
    """Advance quiet runs in one call (False: step every tick, to compare with)."""

    def __init__(self, ctx: TrialContext, components: Sequence[Component]) -> None:
        self.ctx = ctx
        self.components = sorted(components, key=lambda c: ROLE_ORDER.index(c.role))
        for component in self.components:
            component.period_ticks = ctx.clock.ticks_in(
                component.period_s, what=f"{component.name}.period"
            )
            component.on_resting_changed = self._mark_changed
        ctx.bus.check_wiring((c.name, c.writes, c.reads) for c in self.components)
        self.hyperperiod = math.lcm(*(c.period_ticks for c in self.components))
        writer_of = {name: c for c in self.components for name in c.writes}
        self._writers = {c.name: sorted({writer_of[name] for name in c.reads},
                                        key=self.components.index)
                         for c in self.components}
        self._every_step: list[list[Callable[[int], None]]] = [
            [c.step for c in self.components if (k + 1) % c.period_ticks == 0]
            for k in range(self.hyperperiod)]
        self._changed = True
        self._schedule: list[list[Callable[[int], None]]] = []
        self._idle: list[int] = []
        vehicles = [c for c in self.components if c.advances_quietly]
        watchers = [c for c in self.components if c.watches_quietly]
        self._quiet_pair = ((vehicles[0], watchers[0])
                            if len(vehicles) == 1 and len(watchers) == 1 and self.uses_quiet_runs else None)
        self._quiet_run: list[int] = []

    def _mark_changed(self) -> None:
        self._changed = True

    def _build_schedule(self) -> None:
        """Per tick of the hyperperiod, the step methods to call, and how many ticks to the
        next tick with any (a precomputed list keeps the 1 kHz loop free of per-component
        tests)."""
        hyper = self.hyperperiod
        due: dict[str, list[bool]] = {}
        for component in self.components:
            period = component.period_ticks
            ticks = [(k + 1) % period == 0 for k in range(hyper)]
            if component.resting:
                order = self.components.index(component)
                woken = [False] * hyper
                for writer in self._writers[component.name]:
                    if self.components.index(writer) < order:
                        woken = [w or d for w, d in zip(woken, due[writer.name], strict=True)]
                    elif not writer.resting:
                        # A later writer's output is seen from the next tick on. A resting
                        # one puts nothing new on the bus (it declared its rest in a step
                        # that did not, and the tick it wakes the schedule is rebuilt).
                        woken = [w or k % writer.period_ticks == 0 for k, w in enumerate(woken)]
                ticks = [t and w for t, w in zip(ticks, woken, strict=True)]
            due[component.name] = ticks
        self._schedule = [[c.step for c in self.components if due[c.name][k]] for k in range(hyper)]
        # Ticks from each tick of the hyperperiod to the next with any step, cyclically, in
        # (0, hyper]: one backward pass, as a hyperperiod runs to thousands of ticks (a 60 Hz
        # view beside a 4 Hz console at 1 kHz: 4250) and is rebuilt whenever a rest changes.
        self._idle = [EventQueue.NEVER] * hyper
        busy = [k for k in range(hyper) if self._schedule[k]]
        if busy:
            next_busy = busy[0] + hyper
            for k in range(hyper - 1, -1, -1):
                self._idle[k] = next_busy - k
                if self._schedule[k]:
                    next_busy = k
        self._quiet_run = self._quiet_run_lengths()
        self._changed = False

    def _quiet_run_lengths(self) -> list[int]:
        """Per tick of the hyperperiod, how many ticks from it on (cyclically) step only the
        quiet pair (0: it steps something else too)."""
        hyper = self.hyperperiod
        if self._quiet_pair is None:
            return [0] * hyper
        vehicle, watcher = self._quiet_pair
        pair = sorted((vehicle, watcher), key=self.components.index)
        quiet_steps = [c.step for c in pair]
        quiet = [steps == quiet_steps for steps in self._schedule]
        if all(quiet):
            return [hyper] * hyper
        runs = [0] * hyper
        count = 0
        for k in range(2 * hyper - 1, -1, -1):  # twice round, for the runs that wrap
            count = count + 1 if quiet[k % hyper] else 0
            if k < hyper:
                runs[k] = count
        return runs

    def _advance_quietly(self, tick: int, ticks: int) -> int:
        """Let the quiet pair's vehicle advance up to ``ticks`` ticks from ``tick``; the
        ticks advanced."""
        assert self._quiet_pair is not None
        vehicle, watcher = self._quiet_pair
        limits = watcher.quiet_limits()
        if limits is None or vehicle.resting:
            return 0
        advanced = vehicle.advance_quietly(tick, ticks, limits)
        if advanced:
            watcher.after_quiet()
        return advanced

    def run(self, max_ticks: int, *, pace: float | None = None,
            pacer: TickPacer | None = None) -> RunResult:
        """Run the trial; an exception inside a component ends it as ``aborted``.

        ``pace``: simulated seconds per wall-clock second (1.0 = real time); every
        :data:`PACE_CHECK_S` of simulated time (or each hyperperiod, if shorter) the loop
        sleeps until the wall clock has caught up. ``pacer``: real
        time tick by tick instead (a participant on a rig): every tick waits until it is
        due (:class:`bikesim.hil.pacing.Pacer`). Neither runs as fast as the machine allows.
        """
        if max_ticks <= 0:
            raise InputError("a trial needs at least one tick", field="max_ticks",
                             value=max_ticks, has_value=True)
        if pace is not None and not pace > 0:
            raise InputError("must be > 0", field="pace", value=pace, has_value=True)
        ctx = self.ctx
        phases = ctx.phases
        queue = ctx.queue
        hyper = self.hyperperiod
        tick = 0
        error: BaseException | None = None
        wall_per_tick = None if pace is None else ctx.clock.dt / pace
        pace_ticks = min(hyper, max(1, round(PACE_CHECK_S / ctx.clock.dt)))
        next_pace_tick = pace_ticks if pace is not None else EventQueue.NEVER
        quiet = self._quiet_pair is not None and pacer is None
        stepped_until = 0
        try:
            for component in self.components:
                component.start(ctx)
            wall_start = time.perf_counter()
            if pacer is not None:
                pacer.start()
            while tick < max_ticks and not phases.terminal:
                if pacer is not None:
                    pacer.wait(tick)
                if self._changed:
                    self._build_schedule()
                offset = tick % hyper
                steps = self._schedule[offset]
                if queue.next_tick <= tick:
                    queue.fire_due(tick)
                    if phases.terminal:
                        break
                    # An action may have changed any input: resting components look too.
                    steps = self._every_step[offset]
                elif quiet and tick >= stepped_until and self._quiet_run[offset] > 1:
                    ticks = min(self._quiet_run[offset], queue.next_tick - tick, max_ticks - tick)
                    advanced = self._advance_quietly(tick, ticks) if ticks > 1 else 0
                    if advanced:
                        tick += advanced
                        continue
                    # Declined (a limit at once, or the vehicle cannot now): the rest of this
                    # run is stepped, rather than asked again at each of its ticks.
                    stepped_until = tick + self._quiet_run[offset]
                if steps:
                    for step in steps:
                        step(tick)
                    tick += 1
                else:  # nothing would happen before the next busy tick or action
                    tick = min(tick + self._idle[offset], queue.next_tick, max_ticks)
                if tick >= next_pace_tick:
                    next_pace_tick = (tick // pace_ticks + 1) * pace_ticks
                    assert wall_per_tick is not None
                    ahead = wall_start + tick * wall_per_tick - time.perf_counter()
                    if ahead > 0:
                        time.sleep(ahead)
        except BaseException as exc:
            error = exc
            if not phases.terminal:
                # A bare KeyboardInterrupt is the operator's Ctrl-C; one raised for a signal
                # says which (SIGTERM: bikesim.session.runner.Terminated).
                reason = ((str(exc) or "interrupted by the operator")
                          if isinstance(exc, KeyboardInterrupt) else f"{type(exc).__name__}: {exc}")
                phases.end("aborted", ctx.clock.stamp_ns(tick), reason)
        finally:
            if pacer is not None:
                pacer.finish()
        for component in self.components:
            try:
                component.finish(ctx, tick)
            except BaseException as exc:  # every component must get its chance to finish
                if error is None:
                    error = exc
                if not phases.terminal:
                    phases.end("aborted", ctx.clock.stamp_ns(tick),
                               f"{component.name} failed to finish: {type(exc).__name__}: {exc}")
        return RunResult(tick, error)
