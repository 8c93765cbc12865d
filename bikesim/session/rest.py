"""Between a session's trials: the inter-trial interval, the protocol's breaks, the
operator's pause and notes, and the trials an adaptive practice block leaves unrun.

Everything here is written to ``session.jsonl`` (:mod:`bikesim.record.session`):

- ``rest_start`` when a rest begins (``kind``: ``interval``, ``break`` or ``pause``;
  ``seconds`` [s] planned, or ``until_go``), and ``rest_end`` when a rest of no set length
  (a pause, a break until Go) ends; a timed rest ends with the next ``trial_start``, which
  follows its ``seconds`` after the previous ``trial_end`` (to the millisecond, bar the
  log's own write);
- ``note`` for each of the operator's notes, with ``given_at`` (UTC, ISO 8601, when the
  operator gave it; ``wall_time`` is when it was written);
- ``trial_skipped`` for a trial of an adaptive practice block whose criterion was met
  (``met_at``: the trial that met it).

A rest is taken between two trials run by the same ``bikesim run`` (a resumed session's
first trial starts without one), and only when the session is paced (``--realtime`` or
``--pace``): a simulated run does not wait. While the participant rests, the view shows the
rest scene (``rest`` in docs/scene-protocol.md).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from datetime import UTC, datetime, timedelta
from pathlib import Path
from typing import TYPE_CHECKING, Any

from bikesim.protocol.schedule import practice_left
from bikesim.record.session import SessionLog, read_session_log

if TYPE_CHECKING:
    from bikesim.display.link import ViewServer
    from bikesim.protocol.planning import TrialPlan
    from bikesim.protocol.protocol import BreakSettings, ProtocolSettings
    from bikesim.session.control import SessionControl

POLL_S = 0.05
"""s; how often a rest looks at the clock when no command arrives (a command wakes it)."""

FINAL_SPIN_S = 0.002
"""s; the last stretch of a timed rest is spun, so that it ends within a millisecond."""


def practice_skips(protocol: ProtocolSettings | None, plans: Sequence[TrialPlan],
                   log_path: Path) -> dict[int, int]:
    """The trials that adaptive practice blocks' met criteria leave unrun, each with the
    trial that met its block's criterion (:func:`~bikesim.protocol.schedule.practice_left`);
    decided from ``log_path``'s ``trial_end`` records alone (the last of each trial), so a
    resumed session decides the same."""
    if protocol is None or not any(block.until is not None for block in protocol.blocks):
        return {}
    outcomes: dict[int, str] = {}
    for record in read_session_log(log_path).records:
        if record["event"] == "trial_end" and isinstance(record.get("trial"), int):
            outcomes[record["trial"]] = str(record.get("outcome"))
    return practice_left(protocol, plans, outcomes)


class Rest:
    """The session's rests and log records between trials (see the module)."""

    def __init__(self, protocol: ProtocolSettings | None, control: SessionControl,
                 session: SessionLog, view: ViewServer | None, *, paced: bool,
                 poll: Callable[[], object] = lambda: None) -> None:
        self.protocol, self.control, self.session, self.view = protocol, control, session, view
        self.paced = paced
        self.poll = poll
        """Called at every look while resting: where a source of commands that needs to be
        read between trials (the console's messages) is read."""
        self._skipped = {record.get("trial") for record in read_session_log(session.path).records
                         if record["event"] == "trial_skipped"}

    def write_notes(self) -> None:
        """Write the operator's notes given since the last call."""
        for note in self.control.take_notes():
            self.session.append("note", text=note.text, given_at=note.given_at.isoformat())

    def skip(self, plan: TrialPlan, met_at: int) -> None:
        """Leave ``plan`` unrun: its block's criterion was met at trial ``met_at``."""
        if plan.index in self._skipped:
            return  # logged by an earlier run of this session
        self._skipped.add(plan.index)
        self.session.append("trial_skipped", trial=plan.index, block=plan.block, met_at=met_at,
                            reason="the block's practice criterion was met")

    def between(self, before: TrialPlan, after: TrialPlan, end: dict[str, Any]) -> None:
        """The rest between trial ``before``, which ended with the log record ``end``, and
        trial ``after``: the protocol's break after ``before``'s block if ``after`` starts
        another block, else the inter-trial interval; counted from ``end``'s time."""
        protocol = self.protocol
        if protocol is None or not self.paced:
            return
        rest = (next((b for b in protocol.breaks if b.after_block == before.block), None)
                if after.block != before.block else None)
        if rest is not None:
            self._break(rest, before, datetime.fromisoformat(end["wall_time"]))
        elif protocol.inter_trial_interval > 0:
            self._timed("interval", protocol.inter_trial_interval,
                        datetime.fromisoformat(end["wall_time"]), None, before)

    def hold_while_paused(self, upcoming: TrialPlan) -> None:
        """While the operator's pause lasts, wait (showing the rest scene)."""
        control = self.control
        if not control.paused:
            return
        self.session.append("rest_start", kind="pause", before_trial=upcoming.index)
        self._show(None, "Please wait")
        while control.paused and not control.ended:
            self.poll()
            control.wait(POLL_S)
            self.write_notes()
        self.session.append("rest_end", kind="pause", before_trial=upcoming.index)

    def _break(self, rest: BreakSettings, before: TrialPlan, ended: datetime) -> None:
        if rest.seconds is not None:
            self._timed("break", rest.seconds, ended, rest.message, before)
            return
        control = self.control
        self.session.append("rest_start", kind="break", until_go=True, after_block=before.block)
        self._show(None, rest.message or "Please wait")
        control.discard_go()
        while control.take_go() is None and not control.ended:
            self.poll()
            control.wait(POLL_S)
            self.write_notes()
        self.session.append("rest_end", kind="break", after_block=before.block)

    def _timed(self, kind: str, seconds: float, ended: datetime, message: str | None,
               before: TrialPlan) -> None:
        """Rest until ``seconds`` [s] after ``ended`` (the previous trial's end, wall clock)."""
        self.session.append("rest_start", kind=kind, seconds=seconds, after_trial=before.index)
        deadline = ended + timedelta(seconds=seconds)
        control = self.control
        self._show((deadline - datetime.now(UTC)).total_seconds(), message)  # the page counts down
        while (left := (deadline - datetime.now(UTC)).total_seconds()) > FINAL_SPIN_S:
            if control.ended:
                break
            self.poll()
            left = (deadline - datetime.now(UTC)).total_seconds()
            control.wait(min(POLL_S, left - FINAL_SPIN_S))
            self.write_notes()
        while datetime.now(UTC) < deadline and not control.ended:
            pass
        # No rest_end: the next trial_start is its end, and an fsync here would delay it.

    def _show(self, seconds_left: float | None, message: str | None) -> None:
        if self.view is not None:
            from bikesim.display.protocol import rest_message

            self.view.send_control(rest_message(seconds_left, message))
