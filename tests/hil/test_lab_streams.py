"""The lab's LSL outlets with real liblsl on this machine: inlets opened here receive every
marker of a trial and its state, stamped on LSL's clock, and the trial file's recorded
clock mapping takes each stamp back to the event's sim time. Where LSL cannot start, a run
refuses with one line before anything is written."""

from __future__ import annotations

import contextlib
import math
import socket
import uuid
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import orjson
import pylsl
import pytest

from bikesim.hil.lab import lab_streams
from bikesim.hil.lsl import EVENTS_STREAM, STATE_CHANNELS, STATE_STREAM, LabOutlets, open_outlets
from bikesim.hil.pacing import Pacer
from bikesim.protocol.load import load_experiment
from bikesim.review.trial import open_trial
from bikesim.session.trial import run_trial
from bikesim.sim.events import TrialEvent
from bikesim.sim.phases import marker_name
from tests.conftest import ROOT, run_cli

EXPERIMENT = f"""
name: lab-streams
seed: 5
traffic: {{scenario: "{ROOT / 'traffic' / 'one-lane'}"}}
rider: {{critical_gap: 3.0, pedal_torque: 40.0}}
participants: [P01]
trials:
  - timeout: 10
    lanes:
      near_1: {{lag: 1.0, gaps: [2.0, 4.5], speed: 8.0}}
lab: {{lsl: true}}
"""
RESOLVE_S = 10.0  # s an inlet waits to find, then to connect to, an outlet on this machine


@pytest.fixture
def experiment(tmp_path: Path) -> Path:
    path = tmp_path / "lab.yaml"
    path.write_text(EXPERIMENT)
    return path


class Inlets:
    """An inlet on each of one session's outlets (found by their source id), connected."""

    def __init__(self, source_id: str) -> None:
        self.events = self._inlet(f"{source_id}/events")
        self.state = self._inlet(f"{source_id}/state")

    @staticmethod
    def _inlet(source_id: str) -> Any:
        [info] = pylsl.resolve_byprop("source_id", source_id, timeout=RESOLVE_S)
        inlet = pylsl.StreamInlet(info, max_buflen=360, recover=False)
        inlet.open_stream(timeout=RESOLVE_S)  # samples pushed from now on reach it
        return inlet

    def markers(self) -> list[tuple[dict[str, Any], float]]:
        """Every marker up to and with the trial's end, and its time stamp [s]."""
        received: list[tuple[dict[str, Any], float]] = []
        while not received or received[-1][0]["event"] != "trial_end":
            sample, stamp = self.events.pull_sample(timeout=RESOLVE_S)
            assert sample is not None, f"no trial_end marker; received {received}"
            received.append((orjson.loads(sample[0]), stamp))
        return received

    def samples(self, count: int) -> list[tuple[list[float], float]]:
        received = []
        while len(received) < count:
            sample, stamp = self.state.pull_sample(timeout=RESOLVE_S)
            assert sample is not None, f"{len(received)} of {count} state samples"
            received.append((sample, stamp))
        return received


@pytest.fixture
def outlets() -> Iterator[tuple[LabOutlets, Inlets]]:
    source_id = f"bikesim-test/{uuid.uuid4()}"
    opened = open_outlets(source_id, 100.0)
    try:
        yield opened, Inlets(source_id)
    finally:
        opened.close()


def _run(experiment: Path, path: Path, lab: LabOutlets, pacer: Pacer | None) -> None:
    loaded = load_experiment(experiment).for_participant("P01")
    plan = loaded.trials[0]
    result = run_trial(loaded, plan, "P01", path, pacer=pacer,
                       observers=(lab_streams(loaded, plan, "P01", lab, pacer),))
    assert result.error is None and result.summary["outcome"] == "cleared", result.summary


def _expected_markers(events: list[dict[str, Any]]) -> list[tuple[str, float]]:
    """The markers the file's events make (by their definition), and their sim times [s]."""
    made = [("trial_start", 0.0)]
    for event in events:
        name = marker_name(TrialEvent(event["kind"], round(event["t"] * 1e9),
                                      {k: v for k, v in event.items() if k not in ("kind", "t")}))
        if name is not None:
            made.append((name, event["t"]))
    return made


def _mapping(metadata: dict[str, dict[str, str]]) -> tuple[dict[str, float], dict[str, float]]:
    start, end = metadata["lab_clock_start"], metadata["lab_clock_end"]
    return ({key: float(value) for key, value in start.items()},
            {key: float(value) for key, value in end.items()})


def _metadata(path: Path) -> dict[str, dict[str, str]]:
    from mcap.reader import make_reader

    with open(path, "rb") as stream:
        return {record.name: dict(record.metadata)
                for record in make_reader(stream).iter_metadata()}


def test_a_real_time_trial_puts_every_marker_on_lsl_at_its_event_time(
        experiment: Path, tmp_path: Path, outlets: tuple[LabOutlets, Inlets]) -> None:
    lab, inlets = outlets
    path = tmp_path / "trial-001.mcap"
    _run(experiment, path, lab, Pacer(0.001, realtime_priority=False))
    view = open_trial(path)
    received = inlets.markers()
    expected = _expected_markers(view.events)
    # Every marker, in order, each with the trial's participant and number and its sim time.
    assert [(m["event"], m["t"]) for m, _ in received] == expected
    assert {m["participant"] for m, _ in received} == {"P01"}
    assert {m["trial"] for m, _ in received} == {1}
    kinds = {name for name, _ in expected}
    assert {"trial_start", "gap_presented", "decision", "start_moving", "lane_entry", "lane_exit",
            "trial_end"} <= kinds, kinds
    assert received[-1][0]["outcome"] == "cleared"
    # Each stamp, taken through the mapping the file recorded, is the event's time.
    start, end = _mapping(_metadata(path))
    rate = (end["sim_time"] - start["sim_time"]) / (end["lsl"] - start["lsl"])
    for marker, stamp in received:
        mapped = start["sim_time"] + (stamp - start["lsl"]) * rate
        assert abs(mapped - marker["t"]) <= 1e-3, (marker, mapped)
    # The monotonic clock and LSL's run at one rate; the trial took its sim time.
    assert (end["monotonic"] - start["monotonic"]) == pytest.approx(end["sim_time"], abs=1e-6)
    # The end is the last tick's, within one tick of the (interpolated) outcome.
    assert 0 <= end["sim_time"] - view.summary["duration"] < 1e-3


def test_the_state_stream_is_the_files_bike_state_at_each_log_time(
        experiment: Path, tmp_path: Path, outlets: tuple[LabOutlets, Inlets]) -> None:
    lab, inlets = outlets
    path = tmp_path / "trial-001.mcap"
    _run(experiment, path, lab, Pacer(0.001, realtime_priority=False))
    view = open_trial(path)
    state = view.table("/bike/state")
    rider = view.table("/rider/input")
    samples = inlets.samples(len(state))
    start, end = _mapping(_metadata(path))
    rate = (end["sim_time"] - start["sim_time"]) / (end["lsl"] - start["lsl"])
    labels = [label for label, _unit in STATE_CHANNELS]
    for (values, stamp), row, pedal in zip(samples, state.itertuples(), rider["pedal_torque"],
                                           strict=True):
        sample = dict(zip(labels, values, strict=True))
        assert start["sim_time"] + (stamp - start["lsl"]) * rate == pytest.approx(row.t, abs=1e-3)
        assert (sample["x"], sample["y"], sample["speed"], sample["heading"]) == (
            row.x, row.y, row.speed, row.heading)
        assert sample["pedal_torque"] == pedal
        assert math.isnan(sample["lean"])  # the upright bicycle has no lean
    # Once the bicycle moves, the nearest vehicle's distance comes as close as the summary's
    # minimum distance, and no closer (both between footprints at the same SUMO states).
    moving = view.summary["start_moving"]
    after = [dict(zip(labels, values, strict=True)) for (values, _), t in zip(samples, state["t"],
                                                                             strict=True)
             if t >= moving]
    [lane] = view.summary["lanes"]
    assert min(s["nearest_distance"] for s in after) == pytest.approx(lane["min_distance"]["value"],
                                                                       abs=1e-9)


def test_a_simulated_trial_puts_every_marker_on_lsl_in_order(
        experiment: Path, tmp_path: Path, outlets: tuple[LabOutlets, Inlets]) -> None:
    lab, inlets = outlets
    path = tmp_path / "trial-001.mcap"
    _run(experiment, path, lab, None)
    received = inlets.markers()
    assert [(m["event"], m["t"]) for m, _ in received] == _expected_markers(open_trial(path).events)
    stamps = [stamp for _, stamp in received]
    assert stamps == sorted(stamps)
    start, end = _mapping(_metadata(path))
    # Stamped as the loop computed them: none before the first tick the mapping starts at,
    # less its sim time (a marker of sim time 0 is that much earlier), none after the end.
    assert start["lsl"] - start["sim_time"] <= stamps[0] and stamps[-1] <= end["lsl"]


def test_run_opens_both_outlets_and_counts_what_it_sent(experiment: Path, tmp_path: Path) -> None:
    done = run_cli("run", experiment, "--out", tmp_path / "runs")
    assert done.returncode == 0, done.stderr
    assert "LSL outlets bikesim-events and bikesim-state open" in done.stderr
    view = open_trial(tmp_path / "runs" / "lab-streams" / "P01" / "trial-001.mcap")
    lab = view.summary["lab"]
    assert lab["markers_sent"] == len(_expected_markers(view.events))
    # A sample at each log time, the trial's start and end among them.
    assert lab["samples_sent"] == len(view.table("/bike/state"))
    assert view.table("/lab/lsl")["markers_sent"].iloc[-1] <= lab["markers_sent"]
    assert (EVENTS_STREAM, STATE_STREAM) == ("bikesim-events", "bikesim-state")


def test_lab_lsl_where_lsl_cannot_start_is_one_line_and_nothing_is_written(
        experiment: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # liblsl's own settings file: one port to open outlets on, that port taken, no other.
    taken = socket.socket()
    taken.bind(("0.0.0.0", 0))
    taken.listen()
    port = taken.getsockname()[1]
    datagram = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    with contextlib.suppress(OSError):  # taken for datagrams by another: unusable all the same
        datagram.bind(("0.0.0.0", port))
    config = tmp_path / "lsl_api.cfg"
    config.write_text(f"[ports]\nBasePort = {port}\nPortRange = 1\nAllowRandomPorts = false\n"
                      "IPv6 = disable\n[log]\nlevel = -3\n")
    out = tmp_path / "runs"
    monkeypatch.setenv("LSLAPICFG", str(config))
    try:
        done = run_cli("run", experiment, "--out", out)
    finally:
        taken.close()
        datagram.close()
    assert done.returncode == 2, done.stderr
    [line] = done.stderr.splitlines()
    line_of_lab = EXPERIMENT.splitlines().index("lab: {lsl: true}") + 1
    assert line.startswith(f"bikesim: error: {experiment}:{line_of_lab}:"), line
    assert "lab.lsl" in line and "LSL cannot start here" in line, line
    assert done.stdout == ""
    assert not out.exists()
