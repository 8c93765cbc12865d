"""What the operator tells a running session: Go, pause, resume, abort, end, a note.

One :class:`SessionControl` belongs to one ``bikesim run``. Every source of the operator's
commands (the terminal's keys, a UDP trigger, the operator's console) calls its methods,
from any thread; the session's loop consults it between trials and, through
:class:`bikesim.session.start.TrialStartGate`, at every traffic step of a trial.
"""

from __future__ import annotations

import socket
import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from datetime import UTC, datetime
from types import TracebackType
from typing import TextIO

from bikesim.errors import BikesimError


class OperatorAbort(BikesimError):
    """The operator aborted the trial. It ends the trial by the failsafe's path: the loop
    stops, every component finishes (the rig's torques go to 0), the platform is brought
    home, the file is finished, and the outcome is ``aborted``."""


@dataclass(frozen=True)
class Note:
    """A note of the operator's: its text and when it was given (the wall clock, UTC)."""

    text: str
    given_at: datetime


class SessionControl:
    """The operator's commands to one session, safe to give from any thread.

    Every method returns at once and never raises for a command that comes at the wrong
    time (a Go while no trial waits is kept for the next wait; see :meth:`go`).

    - :meth:`go`: Go. A trial whose start rule is ``operator_go`` starts its traffic at
      the first traffic step after the Go (SUMO's step, 10 ms in the demos); a break with
      ``until_go`` ends. A Go given before anything waits is kept until the next wait
      consumes it (one Go starts one wait's end, however many are given meanwhile).
    - :meth:`pause_after_trial`: the session waits after the running trial (or before the
      next, between trials) until :meth:`resume`; the participant's view shows the rest
      scene meanwhile.
    - :meth:`resume`: the session goes on after a pause.
    - :meth:`abort_trial`: the running trial ends ``aborted`` by the failsafe's path
      (:class:`OperatorAbort`); the session stops after it, as after any aborted trial
      (running the same command again goes on). Between trials it does nothing.
    - :meth:`end_session`: no further trial starts; the running one ends as it would.
    - :meth:`note`: free text for ``session.jsonl``, written with the wall time it was
      given (``event: note``); the session's loop writes it at its next look
      (between trials, or in a trial's wait), and before the session ends.

    What the session's loop calls: :attr:`listen` (read a source that only the loop's own
    thread reads), :meth:`take_go` (consume a Go), :meth:`abort_requested`,
    :meth:`wait` (sleep until a command or a time), :meth:`take_notes`, and the read-only
    properties :attr:`paused`, :attr:`ended` and :attr:`last_go`.
    """

    def __init__(self) -> None:
        self._changed = threading.Condition()
        self._go_at: float | None = None
        self._last_go: float | None = None
        self._paused = False
        self._ended = False
        self._abort = False
        self._notes: list[Note] = []
        self.listen: Callable[[], object] = lambda: None
        """Called by the loop's thread at each of a trial's looks for a Go or an abort (every
        traffic step, :class:`bikesim.session.start.TrialStartGate`), before it looks: the
        console's commands arrive with the view's reports, which only the loop reads, so
        during a trial the session sets this to the scene stream's reader and a Go pressed
        on the console is taken at the next SUMO step, not at the next display frame."""

    # What the operator's sources call.

    def go(self, at: float | None = None) -> None:
        """Go (see the class), given at ``at`` [s, ``time.monotonic()``; None: now]: a source
        that stamps the operator's press (the console's server) passes its stamp, so that
        the file's Go is the press, not the moment the loop read it."""
        with self._changed:
            now = time.monotonic() if at is None else at
            if self._go_at is None:
                self._go_at = now
            self._last_go = now
            self._changed.notify_all()

    def pause_after_trial(self) -> None:
        with self._changed:
            self._paused = True
            self._changed.notify_all()

    def resume(self) -> None:
        with self._changed:
            self._paused = False
            self._changed.notify_all()

    def abort_trial(self) -> None:
        with self._changed:
            self._abort = True
            self._changed.notify_all()

    def end_session(self) -> None:
        with self._changed:
            self._ended = True
            self._changed.notify_all()

    def note(self, text: str) -> None:
        with self._changed:
            # The wall clock, read as the note is given: one derived later from the
            # monotonic clock would carry the error of pairing the two clocks.
            self._notes.append(Note(text, datetime.now(UTC)))
            self._changed.notify_all()

    # What the session's loop calls.

    def take_go(self) -> float | None:
        """The time [s, ``time.monotonic()``] of the Go given since the last one taken,
        None if none was; the Go is consumed."""
        with self._changed:
            given, self._go_at = self._go_at, None
            return given

    def discard_go(self) -> None:
        """Forget a Go given before a wait began (a Go meant for an earlier wait)."""
        with self._changed:
            self._go_at = None

    def abort_requested(self) -> bool:
        """Whether the operator asked to abort the running trial; the request is consumed."""
        with self._changed:
            asked, self._abort = self._abort, False
            return asked

    def take_notes(self) -> list[Note]:
        """The notes given since the last call, oldest first."""
        with self._changed:
            notes, self._notes = self._notes, []
            return notes

    @property
    def last_go(self) -> float | None:
        """When the latest Go was given [s, ``time.monotonic()``], taken or not (None: none)."""
        return self._last_go

    @property
    def paused(self) -> bool:
        return self._paused

    @property
    def ended(self) -> bool:
        return self._ended

    def wait(self, timeout: float) -> None:
        """Sleep until any command arrives or ``timeout`` [s] has passed."""
        with self._changed:
            self._changed.wait(max(0.0, timeout))


class UdpGoTrigger:
    """A Go for every datagram that arrives on ``port`` (any content), on every address of
    the machine, as another instrument's trigger sends it. Bound on entry (a port in use is
    refused before anything is written); a thread of its own receives until exit."""

    def __init__(self, port: int, on_go: Callable[[], None]) -> None:
        self.port, self.on_go = port, on_go
        self._socket: socket.socket | None = None
        self._thread: threading.Thread | None = None

    def __enter__(self) -> UdpGoTrigger:
        from bikesim.errors import InputError

        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            sock.bind(("0.0.0.0", self.port))  # another machine's trigger sends it
        except OSError as exc:
            sock.close()
            raise InputError(f"cannot receive the UDP Go trigger there: {exc.strerror}",
                             field="start.go_port", value=self.port, has_value=True) from None
        sock.settimeout(0.1)
        self._socket = sock
        self._thread = threading.Thread(target=self._receive, name="bikesim-udp-go", daemon=True)
        self._thread.start()
        return self

    def _receive(self) -> None:
        sock = self._socket
        while sock is not None and sock.fileno() >= 0:
            try:
                sock.recv(2048)
            except TimeoutError:
                continue
            except OSError:
                return  # closed on exit
            self.on_go()

    def __exit__(self, kind: type[BaseException] | None, error: BaseException | None,
                 traceback: TracebackType | None) -> None:
        sock, self._socket = self._socket, None
        if sock is not None:
            sock.close()
        if self._thread is not None:
            self._thread.join(timeout=1.0)


TERMINAL_COMMANDS = {
    "": "go", "g": "go", "p": "pause after this trial", "r": "resume", "a": "abort the trial",
    "q": "end the session after this trial", "n TEXT": "a note"}
"""What a line typed on ``bikesim run``'s terminal does (Enter alone is Go)."""


def read_commands(lines: Iterable[str], control: SessionControl) -> None:
    """Give ``control`` the command of every line (:data:`TERMINAL_COMMANDS`) until the
    lines end; a line that is none of them is ignored."""
    actions: dict[str, Callable[[], None]] = {
        "": control.go, "g": control.go, "p": control.pause_after_trial, "r": control.resume,
        "a": control.abort_trial, "q": control.end_session}
    for line in lines:
        text = line.strip()
        if text.startswith("n "):
            control.note(text[2:].strip())
        elif (action := actions.get(text.lower())) is not None:
            action()


def terminal_control(stream: TextIO) -> SessionControl:
    """A session's control that takes the operator's lines typed on ``stream``
    (:data:`TERMINAL_COMMANDS`) from a thread of its own, when ``stream`` is a terminal."""
    control = SessionControl()
    if stream.isatty():
        threading.Thread(target=read_commands, args=(stream, control), daemon=True,
                         name="bikesim-terminal-keys").start()
    return control
