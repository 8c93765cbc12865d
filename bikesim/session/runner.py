"""A participant's session: the trials still to run, each into its own file, in one sitting.

``bikesim run`` is this module with a terminal report. It decides everything before anything
is written (a refusal changes nothing), connects the rig when the participant rides one,
resumes at the first unfinished trial (:mod:`bikesim.record.resume`), appends each trial's
start and end to ``session.jsonl`` and stops at the first aborted trial, whose file is
finished and kept: running the same command again is the operator's confirmation to go on.

What a front end shows is its own business: it is told through :class:`SessionReport`.
"""

from __future__ import annotations

import contextlib
import os
import signal
import stat
import sys
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

from bikesim.errors import BikesimError, InputError
from bikesim.foundation.outputs import check_output_folder

if TYPE_CHECKING:
    from types import FrameType

    from bikesim.display.link import ViewServer
    from bikesim.foundation.streams import PlannedVehicle
    from bikesim.hil.connect import RigConnection
    from bikesim.hil.link import LinkStats
    from bikesim.hil.lsl import LabOutlets
    from bikesim.hil.pacing import Pacer
    from bikesim.protocol.load import LoadedExperiment
    from bikesim.protocol.planning import TrialPlan
    from bikesim.record.session import SessionLog
    from bikesim.session.control import SessionControl
    from bikesim.sim.component import Component


@dataclass(frozen=True)
class SessionRequest:
    """What the operator asked for: whose session of which experiment, paced how, on what.

    ``out``: the output folder (None: the experiment's ``output.folder``); ``pace``:
    simulated seconds per wall-clock second (None: as fast as possible); ``realtime``: every
    tick paced to the wall clock; ``rig``: ``udp://HOST:PORT`` of the rig the participant
    rides (needs ``realtime``); ``rehearsal_watchdog_ms``: a rehearsal's watchdog [ms] instead
    of the experiment's ``rig.link.watchdog``; ``view``: ``[HOST:]PORT`` where the
    participant's view is served (:mod:`bikesim.display`), needs ``realtime`` or ``pace``;
    ``live``: ``[HOST:]PORT`` where each trial's channels are published for Foxglove as it
    runs; ``console``: ``[HOST:]PORT`` where the operator's console is served without a
    participant's view (with ``view``, the console is at its address's ``/console``)."""

    experiment: Path
    participant: str | None = None
    out: Path | None = None
    pace: float | None = None
    new_session: bool = False
    realtime: bool = False
    rig: str | None = None
    rehearsal_watchdog_ms: float | None = None
    view: str | None = None
    live: str | None = None
    console: str | None = None

    def check(self) -> None:
        """Refuse options that do not go together, before the experiment is read."""
        if self.rig is not None and not self.realtime:
            raise InputError("a participant on a rig rides in real time; add --realtime",
                             field="--rig", value=self.rig, has_value=True)
        if self.pace is not None and not self.pace > 0:
            raise InputError("must be > 0 (simulated seconds per wall-clock second)", field="--pace",
                             value=self.pace, has_value=True)
        if self.rehearsal_watchdog_ms is not None and self.rig is None:
            raise InputError("goes with --rig: it is the rig link's watchdog",
                             field="--rehearsal-watchdog-ms", value=self.rehearsal_watchdog_ms,
                             has_value=True)
        if self.view is not None:
            from bikesim.display.link import parse_view_address

            parse_view_address(self.view)
            if self.pace is None and not self.realtime:
                raise InputError("a view is watched in time: add --realtime, or --pace 1 to watch "
                                 "a synthetic rider", field="--view", value=self.view,
                                 has_value=True)
        if self.live is not None:
            from bikesim.display.link import parse_view_address

            parse_view_address(self.live, "--live")
        if self.console is not None:
            from bikesim.display.link import parse_view_address

            parse_view_address(self.console, "--console")
            if self.view is not None:
                raise InputError("the view's server serves the console too, at /console; give "
                                 "--console only without --view", field="--console",
                                 value=self.console, has_value=True)
            if self.pace is None and not self.realtime:
                raise InputError("a console is watched in time: add --realtime, or --pace 1",
                                 field="--console", value=self.console, has_value=True)
        if self.pace is not None and self.realtime:
            raise InputError("goes with --realtime, which paces every tick at real time; give one",
                             field="--pace", value=self.pace, has_value=True)


@dataclass(frozen=True)
class TrialStart:
    """What a front end may want to show of a trial that is about to run."""

    participant: str
    plan: TrialPlan
    trials: int
    """How many trials the participant's plan has."""
    loaded: LoadedExperiment
    pacer: Pacer | None
    link: LinkStats | None
    """The device link's counts (None: no rig)."""

    def vehicles(self) -> list[PlannedVehicle]:
        """Every vehicle of the trial with the SUMO insertion that realises its design."""
        from bikesim.session.trial import planned_vehicles

        return planned_vehicles(self.loaded, self.plan)


class SessionReport(Protocol):
    """What a front end (the terminal, an operator's console) is told as a session runs."""

    def notice(self, line: str) -> None:
        """A line for the operator about the session (the rig answering, say)."""

    def planned(self, lines: Sequence[str]) -> None:
        """What the session will do, before it does anything."""

    def session_started(self, experiment: str, participant: str, session_number: int) -> None:
        """The session's log is open; trials follow."""

    def trial_started(self, trial: TrialStart) -> Sequence[Component]:
        """A trial is about to run: components that only read its bus, to show it as it runs."""

    def trial_finished(self, index: int, summary: dict[str, Any]) -> None:
        """Trial ``index`` ended (any outcome); ``summary`` is its ``/trial/summary``."""

    def session_stopped(self, index: int, path: Path, error: BaseException) -> None:
        """The session stops at trial ``index``, aborted by ``error``; its file ``path`` is kept."""

    def session_finished(self, folder: Path) -> None:
        """Every trial to run ran; their files are in ``folder``."""


class Terminated(KeyboardInterrupt):
    """SIGTERM (a lab PC shutting down, a job scheduler, ``timeout``) or SIGHUP (the terminal
    closed, an SSH connection dropped), taken as the operator's Ctrl-C: as a KeyboardInterrupt
    it takes every path that finishes and keeps an interrupted trial's file, unchanged; its
    text is the aborted trial's reason. ``signum``: the signal's number."""

    def __init__(self, signum: int = signal.SIGTERM) -> None:
        super().__init__(signum)
        self.signum = signum

    def __str__(self) -> str:
        return f"terminated by {signal.Signals(self.signum).name}"


#: The signals that stop the running trial as Ctrl-C does.
STOPPING_SIGNALS: tuple[signal.Signals, ...] = (signal.SIGTERM, signal.SIGHUP)


def stop_once(signum: int, frame: FrameType | None) -> None:
    """A signal handler that stops the running trial as Ctrl-C does (SIGTERM and SIGHUP as
    :class:`Terminated`), once: SIGINT and the :data:`STOPPING_SIGNALS` are ignored from then
    on, so that a second signal close behind the first cannot cut short the finishing of the
    trial's file. ``timeout`` sends SIGTERM to the process and then to its process group, and a
    batch passes its stop on to workers that a terminal's Ctrl-C or the group's SIGTERM reached
    too. After SIGHUP the terminal is gone, and writing to it would fail: what the session
    still says goes nowhere, as under ``nohup``."""
    for number in (signal.SIGINT, *STOPPING_SIGNALS):
        signal.signal(number, signal.SIG_IGN)
    if signum == signal.SIGHUP:
        with open(os.devnull, "wb") as nowhere:
            for fd in (1, 2):
                # A terminal (a character device): isatty() itself fails on one hung up.
                with contextlib.suppress(OSError):
                    if stat.S_ISCHR(os.fstat(fd).st_mode):
                        os.dup2(nowhere.fileno(), fd)
    stop = Terminated(signum) if signum in STOPPING_SIGNALS else KeyboardInterrupt()
    _stops_raised.append(stop)
    if sys.unraisablehook is not _take_a_dropped_stop_again:
        _unraisable_hooks.append(sys.unraisablehook)
        sys.unraisablehook = _take_a_dropped_stop_again
    raise stop


_stops_raised: list[BaseException] = []  # by stop_once, in this process
_unraisable_hooks: list[Callable[[Any], object]] = []  # the hook before ours


def _take_a_dropped_stop_again(unraisable: Any) -> None:
    """``sys.unraisablehook``: a stop that :func:`stop_once` raised while Python code ran
    inside a C callback (numba's compiler, through llvmlite, calls back into Python as it
    loads a kernel) is printed and dropped by ctypes, and the signal would be lost with it,
    the handler gone. The same signal is then sent again, to be taken once the callback
    has returned."""
    stop = unraisable.exc_value
    if not any(stop is raised for raised in _stops_raised):
        _unraisable_hooks[-1](unraisable)
        return
    signum = stop.signum if isinstance(stop, Terminated) else signal.SIGINT
    signal.signal(signum, stop_once)
    threading.Timer(0.01, os.kill, (os.getpid(), signum)).start()


def stop_trials_once() -> None:
    """A batch worker's initializer: the :data:`STOPPING_SIGNALS`, and SIGINT unless it is
    ignored (a background job's), go to :func:`stop_once`. It lives here rather than beside
    the batch because a worker imports it, and the batch's module imports pandas and pyarrow,
    which workers do without."""
    for number in STOPPING_SIGNALS:
        signal.signal(number, stop_once)
    if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
        signal.signal(signal.SIGINT, stop_once)
    _stop_with_the_parent()


def _stop_with_the_parent() -> None:
    """Have this worker stop when the batch's process dies, even by SIGKILL, which no
    handler sees: where it would otherwise wait for work from a parent that is gone, a
    thread that waits for the parent's end sends the worker SIGTERM, so that it finishes its
    trial's file and ends (:func:`bikesim.study.participant.run_participant_locally`). One
    that has not ended :data:`ORPHAN_GRACE_S` later is ended outright."""
    import multiprocessing
    from multiprocessing.connection import wait

    parent = multiprocessing.parent_process()
    if parent is None:
        return
    sentinel = parent.sentinel

    def watch() -> None:
        wait([sentinel])
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(ORPHAN_GRACE_S)
        os._exit(128 + signal.SIGTERM)

    threading.Thread(target=watch, name="bikesim-parent-watch", daemon=True).start()


ORPHAN_GRACE_S = 10.0
"""s; how long a worker whose batch died has to finish its trial's file before it is ended."""


def orphaned() -> bool:
    """Whether this process is a worker whose parent, the batch's process, is gone: its
    end of the pipe from the parent has closed."""
    import multiprocessing
    from multiprocessing.connection import wait

    parent = multiprocessing.parent_process()
    return parent is not None and bool(wait([parent.sentinel], timeout=0))


def run_session(request: SessionRequest, report: SessionReport,
                control: SessionControl | None = None) -> None:
    """Run the participant's trials still to run, each into its file.

    ``control``: where the operator's commands arrive (:class:`SessionControl`; None: a
    control of the session's own, fed by the protocol's UDP Go trigger if it has one).
    Between trials it rests (:mod:`bikesim.session.rest`: the inter-trial interval, the
    protocol's breaks, the operator's pause), skips what an adaptive practice block's met
    criterion leaves, writes the operator's notes, and stops at the operator's end.

    Raises :class:`InputError` for bad options or input before anything is written, and
    :class:`BikesimError` when a trial is aborted (after its file is finished and kept); a
    KeyboardInterrupt (Ctrl-C, or SIGTERM or SIGHUP as :class:`Terminated`) during a trial is passed on
    once its file is finished."""
    from bikesim.protocol.load import load_experiment
    from bikesim.record.resume import Study, prepare_session, resolved_json, start_session
    from bikesim.record.session import participant_lock
    from bikesim.session.control import SessionControl, UdpGoTrigger
    from bikesim.session.rest import Rest, practice_skips
    from bikesim.session.trial import warm_up

    request.check()
    control = control if control is not None else SessionControl()
    loaded = load_experiment(request.experiment)
    experiment = loaded.experiment
    who = request.participant if request.participant is not None else experiment.participants[0]
    loaded.participant_index(who)
    plans = loaded.trials_for(who)  # drawn gaps differ between participants
    root = (request.out if request.out is not None else Path(experiment.output.folder)) \
        / experiment.name / who
    check_output_folder(root, "--out" if request.out is not None else "output.folder")
    study = Study(experiment.name, who, experiment.seed, loaded.sha256,
                  tuple(plan.index for plan in plans), tuple(plan.conditions() for plan in plans),
                  resolved_json(loaded.resolved_yaml))
    # What the operator is told of the set-up waits until every check has passed: a refusal
    # prints its one line and nothing else.
    notices: list[str] = []
    with contextlib.ExitStack() as links:
        connection = None
        if request.rig is not None:
            rig, answered = _rig_connection(request, loaded)
            # The rig must answer before anything is written (a silent rig is bad input).
            connection = links.enter_context(rig)
            notices.append(answered)
        view = None
        served, option = ((request.view, "--view") if request.view is not None
                          else (request.console, "--console"))
        if served is not None:
            from bikesim.display.link import ViewServer

            # Bound before anything is written: a port in use is bad input.
            view = links.enter_context(ViewServer(served, option,
                                                  renderers=request.view is not None))
            if request.view is not None:
                notices.append(f"participant's view at {view.url}")
            notices.append(f"operator's console at {view.console_url}")
            from bikesim.session.console import forward_operator_commands

            forward_operator_commands(view, control)
        # Opened before anything is written: where LSL cannot start is bad input.
        lab = None if experiment.lab is None or not experiment.lab.lsl else links.enter_context(
            contextlib.closing(_lab_outlets(loaded, who)))
        if lab is not None:
            notices.append("LSL outlets bikesim-events and bikesim-state open")
        start = None if loaded.protocol is None else loaded.protocol.start_settings()
        paced = request.realtime or request.pace is not None
        if start is not None and start.go_port is not None and paced:
            # Bound before anything is written: a port in use is bad input.
            links.enter_context(UdpGoTrigger(start.go_port, control.go))
            notices.append(f"a UDP datagram to port {start.go_port} gives Go")
        if start is not None and start.rule == "operator_go" and request.realtime:
            if request.rig is None:
                # The rule holds a participant's traffic (see run_trial's ``held``); the
                # synthetic rider judges the lag from its first step, so its traffic cannot wait.
                notices.append("operator_go: the synthetic rider's traffic starts at once; the "
                               "rule waits for a participant on --rig")
            else:
                notices.append("each trial's traffic starts at the operator's Go: Enter on this "
                               "terminal" + ("" if start.go_port is None else
                                             f", or a UDP datagram to port {start.go_port}"))
        live = None if request.live is None else _live_address(request.live)
        if live is not None:
            notices.append(f"live channels for Foxglove at ws://{live[0]}:{live[1]} while a trial runs")
        with participant_lock(root):
            # Everything is decided before anything is written: a refusal changes nothing.
            session_plan = prepare_session(root, study, new_session=request.new_session)
            for notice in notices:
                report.notice(notice)
            report.planned(session_plan.report(who))
            if not session_plan.to_run:
                if session_plan.writes:
                    start_session(session_plan, study)
                return
            session = start_session(session_plan, study)
            report.session_started(experiment.name, who, session_plan.number)
            progress = _Progress(experiment.name, who, session_plan.number, plans,
                                 {plan.index for plan in plans} - set(session_plan.to_run), view)
            progress.tell(None)
            if view is not None and request.view is not None:
                # No trial before the participant can see it.
                view.wait_for_renderer(lambda: report.notice(
                    f"waiting for the participant's view: open {view.url} (Ctrl-C to stop)"))
            ridden = loaded.for_participant(who)  # the participant's own bicycle and mass
            if request.realtime:
                warm_up(ridden, plans[0], who)
            runs = _Trials(request, ridden, who, plans, connection, view, live, report, progress,
                           control, lab)
            rest = Rest(loaded.protocol, control, session, view, paced=paced,
                        poll=(lambda: None) if view is None else view.poll)
            previous: tuple[TrialPlan, dict[str, Any]] | None = None
            for plan in plans:
                if plan.index not in session_plan.to_run:
                    continue
                rest.write_notes()
                skip = practice_skips(loaded.protocol, plans, session.path).get(plan.index)
                if skip is not None:
                    rest.skip(plan, skip)
                    progress.tell(None, (plan.index, "skipped"))
                    continue
                if previous is not None and not control.ended:
                    rest.between(previous[0], plan, previous[1])
                if not control.ended:
                    rest.hold_while_paused(plan)
                if control.ended:
                    session.append("session_ended", by="operator", before_trial=plan.index)
                    report.notice(f"session ended by the operator before trial {plan.index}; "
                                  "run the same command again to go on")
                    break
                previous = plan, runs.run(plan, session_plan.folder, session)
            rest.write_notes()
            progress.tell(None)
            report.session_finished(session_plan.folder)


class _Progress:
    """The plan's progress, as the operator's console shows it (nothing without a view)."""

    def __init__(self, experiment: str, participant: str, session_number: int,
                 plans: Sequence[TrialPlan], done: set[int], view: ViewServer | None) -> None:
        self.experiment, self.participant, self.session_number = experiment, participant, \
            session_number
        self.plans, self.done, self.view = plans, done, view
        self.outcomes: dict[int, str] = {}

    def tell(self, current: int | None, ended: tuple[int, str] | None = None) -> None:
        """Send the consoles the plan with trial ``current`` running (None: none), after
        ``ended`` (a trial's index and outcome) when one just ended."""
        if ended is not None:
            self.outcomes[ended[0]] = ended[1]
        if self.view is None:
            return
        from bikesim.session.console import session_message

        self.view.send_control(session_message(self.experiment, self.participant,
                                               self.session_number, self.plans, self.done,
                                               self.outcomes, current))


def _lab_outlets(loaded: LoadedExperiment, participant: str) -> LabOutlets:
    """The session's LSL outlets (``lab.lsl``); an :class:`InputError` at ``lab.lsl`` where
    LSL cannot start."""
    from bikesim.hil.lsl import LslUnavailable, open_outlets

    experiment = loaded.experiment
    try:
        return open_outlets(f"bikesim/{experiment.name}/{participant}",
                            experiment.output.log_rate_hz)
    except LslUnavailable as exc:
        raise loaded.document.error(f"LSL cannot start here: {exc}; see liblsl's settings "
                                    "(lsl_api.cfg, LSLAPICFG), or leave lab.lsl out",
                                    ("lab", "lsl"), value=True) from None


def _live_address(address: str) -> tuple[str, int]:
    """(host, port) for the trials' live servers, checked free before anything is written;
    port 0 becomes one free port, the same for every trial."""
    from bikesim.display.link import listening_socket

    probe = listening_socket(address, "--live")
    host, port = probe.getsockname()[:2]
    probe.close()
    return host, port


def _rig_connection(request: SessionRequest, loaded: LoadedExperiment) -> tuple[RigConnection, str]:
    """The rig's connection, not yet made, and what to tell the operator once it answers."""
    from bikesim.hil.connect import RigConnection, rehearsal_link
    from bikesim.hil.protocol import DeviceLimits
    from bikesim.rig.settings import RigSettings
    from bikesim.session.trial import participant_wiring

    assert request.rig is not None
    participant_wiring(loaded)  # what the link cannot drive is refused before anything runs
    experiment = loaded.experiment
    settings = experiment.rig if experiment.rig is not None else RigSettings()
    platform = experiment.platform
    rehearsal = request.rehearsal_watchdog_ms
    link_settings = settings.link if rehearsal is None else rehearsal_link(settings.link, rehearsal)
    connection = RigConnection(
        request.rig, link_settings,
        DeviceLimits.from_rig(settings, None if platform is None else platform.to_config()),
        rehearsal=rehearsal is not None)
    return connection, (f"rig at {request.rig} answers ({link_settings.rate_hz} Hz, watchdog "
                  f"{link_settings.watchdog * 1e3:g} ms"
                  + ("" if rehearsal is None else
                     f", a rehearsal's: the experiment's is {settings.link.watchdog * 1e3:g} ms"
                     "; not for a participant") + ")")


class _Trials:
    """Runs a session's trials one by one, each logged at its start and end."""

    def __init__(self, request: SessionRequest, ridden: LoadedExperiment, participant: str,
                 plans: Sequence[TrialPlan], connection: RigConnection | None,
                 view: ViewServer | None, live: tuple[str, int] | None,
                 report: SessionReport, progress: _Progress, control: SessionControl,
                 lab: LabOutlets | None = None) -> None:
        self.request, self.ridden, self.participant = request, ridden, participant
        self.plans, self.connection, self.view, self.report = plans, connection, view, report
        self.live, self.progress, self.control, self.lab = live, progress, control, lab

    def run(self, plan: TrialPlan, folder: Path, session: SessionLog) -> dict[str, Any]:
        """Run ``plan`` into its file in ``folder``; raise when it was aborted, else return
        its ``trial_end`` record."""
        from bikesim.hil.pacing import Pacer
        from bikesim.record.mcap import partial_path
        from bikesim.record.resume import trial_name
        from bikesim.session.trial import run_trial

        path = folder / trial_name(plan.index)
        if path.exists() or partial_path(path).exists():
            raise BikesimError(f"{path} (or its .partial) appeared before the trial started; "
                               "bikesim never overwrites a trial file")
        session.append("trial_start", trial=plan.index, file=path.name)
        connection = self.connection
        pacer = Pacer(self.ridden.clock.dt) if self.request.realtime else None
        observers = self.report.trial_started(TrialStart(
            self.participant, plan, len(self.plans), self.ridden, pacer,
            None if connection is None else connection.link.stats))
        if self.view is not None:
            from bikesim.session.console import ConsoleStatus
            from bikesim.session.trial import planned_vehicles
            from bikesim.session.view import scene_stream

            stream = scene_stream(self.ridden, plan, self.participant, self.view)
            observers = (*observers, stream, ConsoleStatus(
                self.view, plan, planned_vehicles(self.ridden, plan), pacer,
                None if connection is None else connection.link.stats, stream))
        self.progress.tell(plan.index)
        if self.lab is not None:
            from bikesim.hil.lab import lab_streams

            observers = (*observers, lab_streams(self.ridden, plan, self.participant, self.lab, pacer))
        if self.view is not None:
            # The console's Go and abort are taken at SUMO's period, not the display's.
            self.control.listen = stream.read_feedback
        try:
            result = run_trial(self.ridden, plan, self.participant, path, pace=self.request.pace,
                               pacer=pacer, controls=None if connection is None else connection.rider,
                               observers=observers, live=self.live, control=self.control)
        finally:
            self.control.listen = lambda: None
        # Told before the log is appended to, so that a log that cannot be written still
        # leaves the operator the trial's timing.
        self.report.trial_finished(plan.index, result.summary)
        self.progress.tell(None, (plan.index, result.summary["outcome"]))
        end = session.append("trial_end", trial=plan.index, file=path.name,
                             outcome=result.summary["outcome"], reason=result.summary["reason"])
        if result.error is not None:
            self.report.session_stopped(plan.index, path, result.error)
            raise _stopped(plan.index, path, result.error, result.summary["reason"])
        return end


def _stopped(index: int, path: Path, error: BaseException, reason: str) -> BaseException:
    """What ends the session after trial ``index`` was aborted by ``error``."""
    from bikesim.hil.component import FailsafeError
    from bikesim.session.control import OperatorAbort

    if isinstance(error, KeyboardInterrupt):
        return error
    if isinstance(error, OperatorAbort):
        return BikesimError(f"trial {index} {error}: torques were set to 0 and the platform "
                            f"brought home; its file {path} is finished. Run the same command "
                            "again to run it again and go on")
    if isinstance(error, FailsafeError):
        # No next trial until the operator has looked: running the command again is the
        # confirmation.
        return BikesimError(f"trial {index} aborted by the failsafe ({reason}); torques were set "
                            f"to 0 and the platform brought home; its file {path} is finished. "
                            "Check the rider and the rig, then run the same command again to go on")
    return BikesimError(f"trial {index} aborted ({reason}); its file {path} is finished and "
                        "readable; run the same command again to run it again and go on")
