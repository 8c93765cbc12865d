"""The operator's console as the session sees it: what it is sent, and what it asks for.

The console (``/console`` on the view server, :mod:`bikesim.display.server`) draws from the
scene stream, and from two messages of the session's (docs/scene-protocol.md, "Console"):

- ``session``: the participant and the plan with its progress, sent at the session's start
  and at each trial's start and end (:func:`session_message`);
- ``status``: four times a second while a trial runs, its time and phase, the designed gaps
  still to come, the loop's timing and the links' health (:class:`ConsoleStatus`).

The operator's commands come back as ``operator`` messages that
:meth:`~bikesim.display.link.ViewServer.feedback` yields; :func:`forward_operator_commands`
hands each to whatever runs the session's control (:class:`OperatorControl`).
"""

from __future__ import annotations

from collections.abc import Collection, Sequence
from typing import TYPE_CHECKING, Any, Final, Protocol

from bikesim.display.protocol import OPERATOR_COMMANDS, VERSION, Message, status_message
from bikesim.foundation.signal_names import BIKE_SPEED
from bikesim.hil.operator import DesignedGap, designed_gaps
from bikesim.sim.component import Component, TrialContext

if TYPE_CHECKING:
    from bikesim.display.link import ViewServer
    from bikesim.display.stream import SceneStream
    from bikesim.foundation.streams import PlannedVehicle
    from bikesim.hil.link import LinkStats
    from bikesim.hil.pacing import Pacer
    from bikesim.protocol.planning import TrialPlan

STATUS_PERIOD_S: Final = 0.25
"""How often a running trial tells the consoles its status [s]: as often as the terminal's
status line is redrawn (:data:`bikesim.hil.operator.REDRAW_PERIOD_S`)."""


class OperatorControl(Protocol):
    """What the operator's commands act on: the session's control."""

    def go(self, at: float | None = None) -> None: ...

    def pause_after_trial(self) -> None: ...

    def resume(self) -> None: ...

    def abort_trial(self) -> None: ...

    def end_session(self) -> None: ...

    def note(self, text: str) -> None: ...


def apply_operator_command(message: Message, control: OperatorControl) -> bool:
    """Call the method of ``control`` that the ``operator`` message ``message`` asks for
    (``note`` with its text); False, and nothing called, for any other message."""
    command = message.get("command")
    if message.get("type") != "operator" or command not in OPERATOR_COMMANDS:
        return False
    if command == "note":
        text = message.get("text")
        if not isinstance(text, str):
            return False
        control.note(text)
        return True
    if command == "go":
        # The server stamped the press on this machine's monotonic clock (docs/scene-protocol.md).
        stamp = message.get("mono_ns")
        control.go(stamp / 1e9 if isinstance(stamp, int) else None)
        return True
    getattr(control, command)()
    return True


def forward_operator_commands(view: ViewServer, control: OperatorControl) -> None:
    """From now on, every operator's command that ``view`` reads reaches ``control``: while a
    trial runs (its scene stream reads the view's feedback) and between trials, through
    :meth:`~bikesim.display.link.ViewServer.poll`."""
    view.operator_sink = lambda message: apply_operator_command(message, control)


def session_message(experiment: str, participant: str, session_number: int,
                    plans: Sequence[TrialPlan], done: Collection[int],
                    outcomes: dict[int, str], current: int | None) -> Message:
    """The ``session`` message: every trial of the participant's plan (its
    :meth:`~bikesim.protocol.planning.TrialPlan.record`) with its state, ``done`` (ran
    before this session's run, or now: ``outcomes`` holds how it ended), ``running``
    (``current``) or ``to_run``."""
    trials = []
    for plan in plans:
        state = ("running" if plan.index == current
                 else "done" if plan.index in done or plan.index in outcomes else "to_run")
        trials.append({**plan.record(), "state": state, "outcome": outcomes.get(plan.index)})
    return {"type": "session", "version": VERSION, "experiment": experiment,
            "participant": participant, "session": session_number, "current": current,
            "trials": trials}


class ConsoleStatus(Component):
    """Sends the consoles a ``status`` of trial ``plan`` every :data:`STATUS_PERIOD_S`, never
    waiting (:meth:`~bikesim.display.link.ViewServer.send_status`).

    ``vehicles``: the trial's, as :func:`~bikesim.session.trial.planned_vehicles` gives
    them (the designed gaps come from them); ``pacer``: the trial's (None: not paced in real
    time); ``link``: the rig link's counts (None: no rig); ``stream``: the trial's scene
    stream, whose frames sent and dropped are the view link's health."""

    role = "recorder"
    name = "console_status"
    reads = (BIKE_SPEED,)

    def __init__(self, view: ViewServer, plan: TrialPlan, vehicles: Sequence[PlannedVehicle],
                 pacer: Pacer | None, link: LinkStats | None, stream: SceneStream | None) -> None:
        # A whole number of the scene stream's frames, so that the master's hyperperiod
        # (the periods' least common multiple) stays that of the trial without a console.
        super().__init__(STATUS_PERIOD_S if stream is None else
                         stream.period_s * max(1, round(STATUS_PERIOD_S / stream.period_s)))
        self.view, self.trial = view, plan.index
        self.gaps = designed_gaps(vehicles)
        self.pacer, self.link, self.stream = pacer, link, stream

    def start(self, ctx: TrialContext) -> None:
        self.bus = ctx.bus
        self.phases = ctx.phases
        self.dt = ctx.clock.dt
        self.view.send_status(self.status(-1))

    def status(self, tick: int) -> Message:
        """The status at the time of tick ``tick + 1``."""
        t = (tick + 1) * self.dt
        fields: dict[str, Any] = {
            "trial": self.trial, "tick": tick + 1, "t": t, "phase": self.phases.phase,
            "speed": float(self.bus[BIKE_SPEED]), "gaps": _gaps_to_come(self.gaps, t)}
        pacer = self.pacer
        fields["timing"] = None if pacer is None else {
            "ticks": pacer.ticks, "overruns": pacer.overruns,
            "lateness_us": pacer.last_lateness_ns / 1e3}
        link = self.link
        fields["rig_link"] = None if link is None else {
            "accepted": link.accepted, "corrupt": link.corrupt,
            "disordered": link.out_of_order + link.duplicate, "late": link.late,
            "stale": link.stale}
        stream = self.stream
        fields["view_link"] = None if stream is None else {
            "frames_sent": stream.sent, "frames_dropped": stream.dropped,
            "frames_drawn": len(stream.latencies_ns),
            "latency_ms": stream.latencies_ns[-1] / 1e6 if stream.latencies_ns else None}
        return status_message(**fields)

    def step(self, tick: int) -> None:
        self.view.send_status(self.status(tick))


def _gaps_to_come(gaps: Sequence[DesignedGap], t: float) -> list[dict[str, Any]]:
    """The designed gaps not yet closed at ``t`` [s]: each lane's, from the open one on."""
    return [{"lane": gap.lane, "opens": gap.opens, "length": gap.length}
            for gap in gaps if gap.closes > t]
