"""The lockstep master: one owner of time, components in a fixed order."""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from bikesim.errors import InputError
from bikesim.sim.component import ROLE_ORDER, Component, TrialContext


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
    """

    def __init__(self, ctx: TrialContext, components: Sequence[Component]) -> None:
        self.ctx = ctx
        self.components = sorted(components, key=lambda c: ROLE_ORDER.index(c.role))
        for component in self.components:
            component.period_ticks = ctx.clock.ticks_in(
                component.period_s, what=f"{component.name}.period"
            )
        ctx.bus.check_wiring((c.name, c.writes, c.reads) for c in self.components)
        self.hyperperiod = math.lcm(*(c.period_ticks for c in self.components))
        # One precomputed list of step methods per tick of the hyperperiod keeps
        # the 1 kHz loop free of modulo tests per component.
        self._schedule: list[list[Callable[[int], None]]] = [
            [c.step for c in self.components if (k + 1) % c.period_ticks == 0]
            for k in range(self.hyperperiod)
        ]

    def run(self, max_ticks: int, *, pace: float | None = None) -> RunResult:
        """Run the trial; an exception inside a component ends it as ``aborted``.

        ``pace``: simulated seconds per wall-clock second (1.0 = real time); the loop
        sleeps after each hyperperiod until the wall clock has caught up. None runs as
        fast as the machine allows.
        """
        if max_ticks <= 0:
            raise InputError("a trial needs at least one tick", field="max_ticks",
                             value=max_ticks, has_value=True)
        if pace is not None and not pace > 0:
            raise InputError("must be > 0", field="pace", value=pace, has_value=True)
        ctx = self.ctx
        phases = ctx.phases
        queue = ctx.queue
        schedule = self._schedule
        tick = 0
        error: BaseException | None = None
        wall_per_tick = None if pace is None else ctx.clock.dt / pace
        try:
            for component in self.components:
                component.start(ctx)
            wall_start = time.perf_counter()
            # Ticks go in blocks of one hyperperiod so that the step list of a
            # tick is found by position, not by a modulo per tick.
            while tick < max_ticks and not phases.terminal:
                for steps in schedule:
                    if queue.next_tick <= tick:
                        queue.fire_due(tick)
                        if phases.terminal:
                            break
                    for step in steps:
                        step(tick)
                    tick += 1
                    if phases.terminal or tick >= max_ticks:
                        break
                if wall_per_tick is not None:
                    ahead = wall_start + tick * wall_per_tick - time.perf_counter()
                    if ahead > 0:
                        time.sleep(ahead)
        except BaseException as exc:
            error = exc
            if not phases.terminal:
                reason = ("interrupted by the operator" if isinstance(exc, KeyboardInterrupt)
                          else f"{type(exc).__name__}: {exc}")
                phases.end("aborted", ctx.clock.stamp_ns(tick), reason)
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
