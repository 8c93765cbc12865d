"""What every lockstep component is, and the fixed order they step in."""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, ClassVar, Literal, NamedTuple, get_args

import numpy as np

from bikesim.foundation.jit import kernel
from bikesim.foundation.signal_names import Signal
from bikesim.sim.clock import Clock
from bikesim.sim.events import EventLog, EventQueue
from bikesim.sim.phases import PhaseMachine
from bikesim.sim.signals import SignalBus

ComponentRole = Literal[
    "rider",
    "rig_sense",
    "vehicle_dynamics",
    "rig_actuate",
    "platform",
    "traffic",
    "event_detection",
    "recorder",
]
ROLE_ORDER: tuple[ComponentRole, ...] = get_args(ComponentRole)
"""Within one tick components step in this order, so equal inputs give equal outputs."""


@dataclass(slots=True)
class TrialContext:
    """What the master shares with the components of one trial."""

    clock: Clock
    bus: SignalBus
    queue: EventQueue
    events: EventLog
    phases: PhaseMachine
    rng: np.random.Generator


def _nothing() -> None:
    pass


class QuietLimits(NamedTuple):
    """Where a run of quiet ticks must end (see :class:`~bikesim.sim.master.Master`): before
    the tick after which the vehicle's front [m along the path] reaches ``front_at``, its rear
    (the front less ``length`` [m]) reaches ``rear_at``, or its speed [m/s] exceeds
    ``speed_above``. The watcher has something to do at such a tick; before it, nothing.
    With ``still``, the watcher rests while the vehicle's front stands where it is, and the
    run ends before the tick after which it has moved."""

    front_at: float
    rear_at: float
    length: float
    speed_above: float
    still: bool = False


@kernel
def ends_quiet_run(front: float, new_front: float, new_speed: float,
                   limits: QuietLimits) -> bool:
    """Whether a tick that takes the vehicle's front from ``front`` to ``new_front`` [m] at
    ``new_speed`` [m/s] must be left to the steps: the front moved while the watcher rests
    (``limits.still``), or else it stands still or crosses one of the ``limits``."""
    if limits.still:
        return new_front != front
    return (new_speed == 0.0 or new_front == front or new_front >= limits.front_at
            or new_front - limits.length >= limits.rear_at or new_speed > limits.speed_above)


class Component(ABC):
    """One part of the simulator stepped by the master.

    A component with period ``P`` ticks steps at every tick ``k`` with
    ``(k + 1) % P == 0`` and advances its own state from ``t_{k+1-P}`` to
    ``t_{k+1}``, holding the inputs it read from the bus when it stepped
    (zero-order hold). Components earlier in :data:`ROLE_ORDER` have already
    brought their outputs to ``t_{k+1}``; later ones still show ``t_k``. It
    reads the bus names in ``reads`` and writes only those in ``writes``.
    """

    role: ClassVar[ComponentRole]
    name: ClassVar[str]
    # Class attributes; a component whose signals depend on its configuration
    # sets them on the instance in its constructor.
    writes: tuple[Signal, ...] = ()
    reads: tuple[Signal, ...] = ()

    resting = False
    """True while a step with unchanged inputs would change nothing (a bicycle held at
    the kerb). The master then steps the component only at ticks where one of its
    inputs may have changed, so a trial spent waiting for a gap costs little. A
    component changes it through :meth:`set_resting`; it declares a rest only in a
    step that put nothing new on the bus, puts nothing new there while resting, and,
    once stepped with inputs that move it, must clear it in that same step."""

    def __init__(self, period_s: float) -> None:
        self.period_s = period_s
        self.period_ticks = 0  # set by the master once the period is validated
        self.on_resting_changed: Callable[[], None] = _nothing  # the master's hook

    advances_quietly: ClassVar[bool] = False
    """A vehicle that can advance many ticks in one compiled call (:meth:`advance_quietly`)."""

    watches_quietly: ClassVar[bool] = False
    """A component whose step at a tick where only it and the vehicle step has nothing to do
    unless the vehicle crosses its :meth:`quiet_limits`."""

    def advance_quietly(self, tick: int, ticks: int, limits: QuietLimits) -> int:
        """Do what :meth:`step` would do at ``tick``, ``tick + 1``, ... for at most ``ticks``
        ticks with the bus's inputs held, stopping before the first tick that would cross
        ``limits``, change a rest or need anything but the vehicle's own arithmetic; publish
        the last tick's outputs and return how many ticks were advanced (0: none)."""
        raise NotImplementedError(f"{self.name} does not advance quietly")

    def quiet_limits(self) -> QuietLimits | None:
        """What the vehicle may not cross in a run of quiet ticks (None: no run now)."""
        return None

    def after_quiet(self) -> None:
        """Take in a run of quiet ticks the vehicle advanced: what the watcher's steps would
        have kept of them."""

    def set_resting(self, resting: bool) -> None:
        """Declare (or end) a rest; see :attr:`resting`."""
        if resting != self.resting:
            self.resting = resting
            self.on_resting_changed()

    def start(self, ctx: TrialContext) -> None:
        """Publish initial signals; called once, in role order, before tick 0."""

    @abstractmethod
    def step(self, tick: int) -> None:
        """Advance this component's state to the time of tick ``tick + 1``."""

    def finish(self, ctx: TrialContext, end_tick: int) -> None:
        """Called once when the trial has ended, in role order."""

    def measures(self) -> dict[str, Any]:
        """Per-trial measures of this component for the trial summary, under its name
        (after :meth:`finish`); none by default."""
        return {}
