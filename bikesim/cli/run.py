"""``bikesim run`` and ``bikesim virtual-rig``: a participant's session, and a rig to rehearse
one with, on the terminal."""

from __future__ import annotations

import math
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer
from rich.table import Table

from bikesim.cli.common import guarded, stderr, stdout
from bikesim.errors import InputError
from bikesim.foundation.outputs import check_new_file
from bikesim.foundation.text import plural

if TYPE_CHECKING:
    from bikesim.hil.virtual_rig import Faults
    from bikesim.protocol.protocol import MeasureName
    from bikesim.rig.settings import LinkSettings
    from bikesim.session.runner import TrialStart
    from bikesim.sim.component import Component


VIEW_HELP = ("Serve the participant's view at [HOST:]PORT/view (HOST: 127.0.0.1 unless given); "
             "trials start once a browser shows it. Needs --realtime or --pace.")
CONSOLE_HELP = ("Serve the operator's console at [HOST:]PORT/console without a participant's "
                "view (with --view it is at --view's address). Bound to other than loopback, it "
                "asks for the session's token, printed in its URL. Needs --realtime or --pace.")


def run(
    file: Annotated[Path, typer.Argument(help="Experiment YAML file.")],
    participant: Annotated[str | None, typer.Option(
        help="Participant id from the experiment (default: the first listed).")] = None,
    out: Annotated[Path | None, typer.Option(
        help="Output folder (default: the experiment's output.folder).")] = None,
    pace: Annotated[float | None, typer.Option(
        help="Simulated seconds per wall-clock second (1 = real time; default: as fast as "
             "possible).")] = None,
    new_session: Annotated[bool, typer.Option(
        "--new-session", help="Start a new session of the participant (in session-N/ inside "
             "its folder) instead of resuming the current one; earlier files stay as they are."
    )] = False,
    realtime: Annotated[bool, typer.Option(
        "--realtime", help="Pace every tick to the wall clock (tick k due at t0 + k·dt, sleep "
             "then spin), logging the timing on /hil/timing and counting overruns.")] = False,
    rig: Annotated[str | None, typer.Option(
        help="With --realtime: the participant rides the rig at udp://HOST:PORT (a physical "
             "rig or `bikesim virtual-rig`) instead of the synthetic rider; link settings in "
             "the experiment's rig.link.")] = None,
    rehearsal_watchdog_ms: Annotated[float | None, typer.Option(
        help="With --rig, for a rehearsal only: wait this many milliseconds for a sensor packet before "
             "the failsafe instead of the experiment's rig.link.watchdog, e.g. 200 on a loaded "
             "machine; recorded in each trial's summary (rig_link.watchdog).")] = None,
    view: Annotated[str | None, typer.Option(help=VIEW_HELP)] = None,
    live: Annotated[str | None, typer.Option(help=(
        "Publish each trial's channels for Foxglove as it runs, at ws://[HOST:]PORT."))] = None,
    console: Annotated[str | None, typer.Option(help=CONSOLE_HELP)] = None,
) -> None:
    """Run the experiment's trials for one participant and print a results row per trial.

    Run again after a crash, a kill or Ctrl-C, it resumes at the first unfinished trial."""
    from bikesim.session.control import terminal_control
    from bikesim.session.runner import SessionRequest, run_session

    request = SessionRequest(file, participant, out, pace, new_session, realtime, rig,
                             rehearsal_watchdog_ms, view, live, console=console)
    guarded(lambda: run_session(request, TerminalReport(), terminal_control(sys.stdin)))


class TerminalReport:
    """A session on the terminal: progress and timing on stderr, a results row per trial and
    the lags and gaps on stdout, and the operator's status line while a paced trial runs."""

    def __init__(self) -> None:
        from bikesim.review.tables import GAP_COLUMNS

        self.results = Table()
        self.title = ""
        self.measures: tuple[MeasureName, ...] = ()
        self.plans: dict[int, dict[str, str]] = {}
        self.gaps = Table("trial", *GAP_COLUMNS, title="lags and gaps at the conflict points [s]")

    def notice(self, line: str) -> None:
        stderr.print(line)

    def planned(self, lines: Sequence[str]) -> None:
        for line in lines:
            stdout.print(line)

    def session_started(self, experiment: str, participant: str, session_number: int) -> None:
        self.title = f"{experiment} — {participant}" + (
            f", session {session_number}" if session_number > 1 else "")

    def trial_started(self, trial: TrialStart) -> Sequence[Component]:
        from bikesim.hil.operator import OperatorView
        from bikesim.review.tables import result_columns

        if not self.measures:  # the study's measures are the table's columns
            self.measures = trial.loaded.measures
            self.results = Table(*result_columns(self.measures), title=self.title)
        self.plans[trial.plan.index] = trial.plan.metadata()

        stderr.print(f"trial {trial.plan.index}/{trial.trials} …", highlight=False)
        if trial.pacer is None or not sys.stderr.isatty():
            return ()
        return (OperatorView(trial.participant, trial.plan, trial.trials, trial.vehicles(),
                             trial.pacer, trial.link, sys.stderr),)

    def trial_finished(self, index: int, summary: dict[str, Any]) -> None:
        from bikesim.review.tables import gap_rows, result_row

        for line in _timing_lines(index, summary):
            stderr.print(line)
        self.results.add_row(*result_row(index, summary, self.plans.get(index), self.measures))
        for row in gap_rows(summary):
            self.gaps.add_row(str(index), *row)

    def session_stopped(self, index: int, path: Path, error: BaseException) -> None:
        stdout.print(self.results)
        if isinstance(error, KeyboardInterrupt):
            # str(): empty for Ctrl-C, "terminated by SIGTERM" (session.runner.Terminated).
            how = str(error) or "interrupted"
            stderr.print(f"trial {index} {how}; its file {path} is finished (aborted) and "
                         "kept; run the same command again to run it again and go on")

    def session_finished(self, folder: Path) -> None:
        stdout.print(self.results)
        stdout.print(self.gaps)
        stdout.print(f"trial files: {folder}")


def _timing_lines(index: int, summary: dict[str, Any]) -> list[str]:
    """A paced trial's timing and its rig link's counts, when it had them."""
    lines = []
    timing = summary.get("realtime")
    if timing is not None:
        lines.append(f"trial {index} real time: {plural(timing['ticks'], 'tick')}, "
                     f"{plural(timing['overruns'], 'overrun')}, lateness p50 "
                     f"{timing['lateness_p50'] * 1e6:.0f} µs, p99 "
                     f"{timing['lateness_p99'] * 1e6:.0f} µs, max "
                     f"{timing['lateness_max'] * 1e6:.0f} µs")
    link = summary.get("rig_link")
    if link is not None:
        lines.append(f"trial {index} link: {plural(link['accepted'], 'packet')} used, "
                     f"{link['lost']} lost ({link['loss_share']:.1%}{_overflowed(link)}), {link['corrupt']} "
                     f"corrupt, {link['out_of_order'] + link['duplicate']} disordered, "
                     f"{link['late']} late"
                     + (f"; rehearsal watchdog {link['watchdog'] * 1e3:g} ms"
                        if link["rehearsal_watchdog"] else ""))
    return lines


def _overflowed(link: dict[str, Any]) -> str:
    """What of the loss this PC's full receive buffer made, when it made any."""
    overflowed = link.get("overflowed")
    return f", {overflowed} of them in this PC's full receive buffer" if overflowed else ""


def virtual_rig(
    listen: Annotated[str, typer.Option(help="Where the rig listens, udp://HOST:PORT (port 0: "
                                             "any free port, printed).")],
    rig: Annotated[Path, typer.Option(help="Rig YAML file, or the experiment's (its rig.link sets "
                                           "the packet rate).")],
    rider: Annotated[str, typer.Option(
        help="synthetic (waits --go-after s, then pushes --torque N·m) or a script CSV file "
             "(time,pedal_torque,front_brake,rear_brake,handlebar_angle).")] = "synthetic",
    go_after: Annotated[float, typer.Option(help="Synthetic rider: seconds into each trial "
                                                 "before it pushes off.")] = 3.0,
    torque: Annotated[float, typer.Option(help="Synthetic rider: its pedal torque [N·m].")] = 30.0,
    loss: Annotated[float, typer.Option(help="Fault: share of sensor packets not sent.")] = 0.0,
    delay: Annotated[float, typer.Option(help="Fault: seconds added to every sensor packet.")] = 0.0,
    corrupt: Annotated[float, typer.Option(help="Fault: share of sensor packets with a flipped "
                                                "bit.")] = 0.0,
    silent_after: Annotated[float | None, typer.Option(
        help="Fault: seconds into each trial after which the rig sends nothing.")] = None,
    stuck: Annotated[str | None, typer.Option(
        help="Fault: a sensor stuck at a value from some time into each trial, "
             "NAME=VALUE@SECONDS.")] = None,
    seed: Annotated[int, typer.Option(help="Seed of the loss and corruption draws.")] = 0,
    duration: Annotated[float | None, typer.Option(
        help="Stop after this many seconds (default: at Ctrl-C or SIGTERM).")] = None,
    log: Annotated[Path | None, typer.Option(help="Write every command received to this file, "
                                               "one JSON line each.")] = None,
    stats: Annotated[Path | None, typer.Option(help="Write what the rig counted, and the round "
                                                 "trip's p50/p99/max, to this JSON file at exit.")
                     ] = None,
) -> None:
    """A rig's firmware and its rider in this process, speaking the rig protocol: rehearse a
    real-time session, or test one, without hardware."""
    from bikesim.hil.virtual_rig import Faults, StuckSensor

    guarded(lambda: _virtual_rig(listen, rig, rider, go_after, torque, Faults(
        loss=loss, delay=delay, corrupt=corrupt, silent_after=silent_after,
        stuck=None if stuck is None else StuckSensor.parse(stuck), seed=seed), duration, log, stats))


def _virtual_rig(listen: str, rig_file: Path, rider: str, go_after: float, torque: float,
                 faults: Faults, duration: float | None, log: Path | None, stats: Path | None) -> None:
    import threading

    from bikesim.hil.script import RiderScript, load_script
    from bikesim.hil.virtual_rig import VirtualRig, stop_on_signals, write_stats

    if duration is not None and not (math.isfinite(duration) and duration > 0):
        raise InputError("must be > 0 s", field="--duration", value=duration, has_value=True)
    for option, target in (("--log", log), ("--stats", stats)):
        if target is not None:
            check_new_file(target, option)
    settings = _link_settings(rig_file)
    if rider == "synthetic":
        if not go_after >= 0:
            raise InputError("must be ≥ 0 s", field="--go-after", value=go_after, has_value=True)
        if not 0 < torque <= settings.pedal_torque_max:
            raise InputError(f"must be in (0, {settings.pedal_torque_max:g}] N·m", field="--torque",
                             value=torque, has_value=True)
        script = RiderScript.push_off(go_after, torque)
    else:
        script = load_script(Path(rider))
    stop = threading.Event()
    stop_on_signals(stop)
    virtual = VirtualRig(listen, settings, script, faults, command_log=log)

    def ready(address: str) -> None:
        stdout.print(f"virtual rig listening on {address} ({settings.rate_hz} Hz)")
        sys.stdout.flush()

    result = virtual.run(duration=duration, stop=stop, ready=ready)
    if stats is not None:
        write_stats(result, stats)
    summary = result.as_dict()
    stdout.print(f"virtual rig: {plural(summary['sent'], 'sensor packet')} sent, "
                 f"{plural(summary['commands'], 'command')} received over "
                 f"{plural(summary['trials'], 'trial')}")


def _link_settings(rig_file: Path) -> LinkSettings:
    """The link settings of a rig file, or of an experiment's rig section (the defaults
    when it has none)."""
    from bikesim.foundation.yamlio import load_yaml
    from bikesim.protocol.load import load_experiment
    from bikesim.rig.build import load_rig_file
    from bikesim.rig.settings import RigSettings

    data = load_yaml(rig_file).data
    if isinstance(data, dict) and "name" in data:  # an experiment: its rig section, if any
        section = load_experiment(rig_file).experiment.rig
        return (section if section is not None else RigSettings()).link
    return load_rig_file(rig_file).rig.link
