"""One results row per trial, shared by ``bikesim run`` and ``bikesim review``: where the
trial comes from in its protocol, then the measures its protocol's ``measures`` lists."""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import Any

import orjson

from bikesim.foundation.text import one_based
from bikesim.protocol.planning import plan_columns
from bikesim.protocol.protocol import DEFAULT_MEASURES, MeasureName


def _seconds(value: float | None, digits: int = 3) -> str:
    return "—" if value is None else f"{value:.{digits}f} s"


def _accepted(accepted: Mapping[str, Any] | None) -> str:
    if accepted is None:
        return "—"
    label = "lag" if accepted["kind"] == "lag" else f"gap {one_based(accepted['index'])}"
    designed = accepted["designed"]
    achieved = accepted["achieved"]
    if designed is None:
        return f"{accepted['lane']} {label} (open)"
    return f"{accepted['lane']} {label} {designed:.3f}→{_seconds(achieved)}"


def accepted_label(accepted: Mapping[str, Any] | None) -> str:
    """The accepted gap as the results row prints it: ``near gap 3 4.000→4.000 s``."""
    return _accepted(accepted)


GAP_COLUMNS = ("lane", "definition", "designed: lag, gaps", "achieved: lag, gaps")


def gap_rows(summary: Mapping[str, Any]) -> list[list[str]]:
    """One row per lane: the designed and the achieved lag and gaps [s]."""
    rows = []
    for lane in summary["lanes"]:
        designed = [lane["lag"]["designed"], *lane["gaps"]["designed"]]
        achieved = [lane["lag"]["achieved"], *lane["gaps"]["achieved"]]
        rows.append([lane["lane"], lane["gap_definition"],
                     " ".join(f"{d:.3f}" for d in designed),
                     " ".join("—" if a is None else f"{a:.3f}" for a in achieved)])
    return rows


PLAN_CELLS = ("block: trial, repetition", "factors")
"""The results row's cells that say where the trial comes from in its protocol."""

TIMING_COLUMN = "max |achieved−designed|"
"""The traffic's timing check (``max_timing_error``): the per-trial results row always ends
with it, whatever the protocol's ``measures`` say, for it checks the platform rather than
measuring the participant."""


def _count(key: str) -> Callable[[Mapping[str, Any]], str]:
    return lambda summary: str(len(summary.get(key) or []))


def _per_lane(cell: Callable[[Mapping[str, Any]], str]) -> Callable[[Mapping[str, Any]], str]:
    return lambda summary: ", ".join(f"{lane['lane']} {cell(lane)}" for lane in summary["lanes"])


def _closest_value(name: str, unit: str, digits: int) -> Callable[[Mapping[str, Any]], str]:
    def cell(lane: Mapping[str, Any]) -> str:
        value = lane.get(name)
        return "—" if value is None else f"{value['value']:.{digits}f} {unit}"
    return _per_lane(cell)


def _decision(summary: Mapping[str, Any]) -> str:
    decision = summary.get("decision")
    return _seconds(None if not isinstance(decision, Mapping) else decision.get("t"))


MEASURE_CELLS: dict[MeasureName, tuple[str, Callable[[Mapping[str, Any]], str]]] = {
    "outcome": ("outcome", lambda summary: str(summary["outcome"])),
    "reason": ("reason", lambda summary: str(summary.get("reason") or "—")),
    "duration": ("duration", lambda summary: _seconds(summary.get("duration"))),
    "accepted_gap": ("accepted gap (designed→achieved)",
                     lambda summary: _accepted(summary["accepted_gap"])),
    "start_delay": ("start delay", lambda summary: _seconds(summary["start_delay"])),
    "start_moving": ("start moving", lambda summary: _seconds(summary.get("start_moving"))),
    "decision": ("decision", _decision),
    "crossing_time": ("crossing time", lambda summary: _seconds(summary["crossing_time"])),
    "time_to_spare": ("time to spare", _per_lane(lambda lane: _seconds(lane["time_to_spare"], 2))),
    "min_distance": ("min distance", _closest_value("min_distance", "m", 2)),
    "min_ttc": ("min TTC", _closest_value("min_ttc", "s", 2)),
    "max_timing_error": (TIMING_COLUMN, lambda summary: timing_error(summary["lanes"])),
    "collisions": ("collisions", _count("collisions")),
    "sumo_collisions": ("SUMO collisions", _count("sumo_collisions")),
}
"""Each measure a protocol's ``measures`` may list: its column's header and its cell, from
the trial's ``/trial/summary`` (per-lane measures as ``lane value`` pairs in crossing order)."""


def file_measures(metadata: Mapping[str, str]) -> tuple[MeasureName, ...]:
    """The measures a trial file's study reports (its metadata's ``measures``); the default
    ones for a file written before trial files recorded them."""
    listed = orjson.loads(metadata.get("measures") or "null")
    if not isinstance(listed, list):
        return DEFAULT_MEASURES
    return tuple(name for name in listed if name in MEASURE_CELLS)


def _row_measures(measures: Sequence[MeasureName]) -> list[MeasureName]:
    """The per-trial row's measure columns: ``measures`` in order, the timing check last."""
    return [*(name for name in measures if name != "max_timing_error"), "max_timing_error"]


def result_columns(measures: Sequence[MeasureName] = DEFAULT_MEASURES) -> tuple[str, ...]:
    """The headers of :func:`result_row`'s cells for a study that reports ``measures``."""
    return ("trial", *(MEASURE_CELLS[name][0] for name in _row_measures(measures)), *PLAN_CELLS)


def plan_cells(metadata: Mapping[str, str]) -> list[str]:
    """Where the trial comes from, from its plan's metadata
    (:meth:`bikesim.protocol.planning.TrialPlan.metadata`): ``practice: 2, rep 1`` and the
    factor levels (``speed=30, gap=4``); ``—`` for what an older file does not record."""
    plan = plan_columns(metadata)
    if plan["block"] is None:
        place = "—"
    else:
        place = f"{plan['block']}: {plan['block_trial']}, rep {plan['repetition']}"
        if plan["block_kind"] == "practice" and plan["block"] != "practice":
            place += " (practice)"
    factors = ", ".join(f"{key.removeprefix('factor.')}={value}" for key, value in plan.items()
                        if key.startswith("factor."))
    return [place, factors or "—"]


def result_row(trial: int, summary: Mapping[str, Any], metadata: Mapping[str, str] | None = None,
               measures: Sequence[MeasureName] = DEFAULT_MEASURES) -> list[str]:
    """The cells of one trial's results row, in :func:`result_columns` order: the trial, each
    of ``measures``, the timing check, and where the trial comes from (``metadata``: its
    plan's, :func:`plan_cells`)."""
    return [str(trial), *(MEASURE_CELLS[name][1](summary) for name in _row_measures(measures)),
            *plan_cells(metadata or {})]


def timing_error(lanes: Sequence[Mapping[str, Any]]) -> str:
    """The largest ``|achieved − designed|`` over every lane's lag and gaps that were achieved
    (the lanes' ``max_timing_error``), and how many designed ones were not: their vehicle
    had not reached its conflict point when the trial stopped (an abort, or yielding traffic
    still held up when the run-out after the outcome ended), so there is nothing to compare:
    ``0.000 ms (2 of 7 not reached)``, or ``none of 7 reached``."""
    errors = [lane["max_timing_error"] for lane in lanes if lane["max_timing_error"] is not None]
    designed = sum(1 + len(lane["gaps"]["designed"]) for lane in lanes)
    missing = sum(lane["lag"]["achieved"] is None for lane in lanes) + sum(
        achieved is None for lane in lanes for achieved in lane["gaps"]["achieved"])
    if not designed:
        return "—"
    if not errors:
        return f"none of {designed} reached"
    largest = f"{max(errors) * 1e3:.3f} ms"
    return largest if not missing else f"{largest} ({missing} of {designed} not reached)"


CLOSEST_COLUMNS = ("lane", "min distance", "at", "vehicle", "min TTC", "at", "vehicle")


def _at(value: Mapping[str, Any] | None, unit: str, digits: int) -> list[str]:
    if value is None:
        return ["—", "—", "—"]
    return [f"{value['value']:.{digits}f} {unit}", _seconds(value["t"], 2), str(value["vehicle"])]


def closest_rows(summary: Mapping[str, Any]) -> list[list[str]]:
    """One row per lane: the minimum distance and minimum time-to-collision, each with
    its time and vehicle."""
    return [[lane["lane"], *_at(lane.get("min_distance"), "m", 3), *_at(lane.get("min_ttc"), "s", 3)]
            for lane in summary["lanes"]]


COLLISION_COLUMNS = ("t", "detected by", "vehicle", "lane", "relative speed")


def collision_rows(summary: Mapping[str, Any]) -> list[list[str]]:
    """Every collision: bikesim's geometric ones (``collisions``) and SUMO's (``sumo_collisions``),
    in time order."""
    found = [("bikesim", event) for event in summary.get("collisions", [])]
    found += [("SUMO", event) for event in summary.get("sumo_collisions", [])]
    found.sort(key=lambda pair: pair[1]["t"])
    return [[_seconds(event["t"]), source, str(event.get("vehicle", "—")), str(event.get("lane", "—")),
             "—" if event.get("relative_speed") is None else f"{event['relative_speed']:.2f} m/s"]
            for source, event in found]


FIDELITY_COLUMNS = ("part", "unit", "measure", "value")
_FIDELITY_UNITS = {"torque": "N·m", "time": "s", "mass": "kg", "inertia": "kg·m²"}


def _fidelity_unit(part: str, measure: str) -> str:
    if "speed" in measure:
        return "m/s" if part == "pedal" else "rad/s"
    if "relative" in measure:
        return "-"
    return next((unit for word, unit in _FIDELITY_UNITS.items() if word in measure), "")
FIDELITY_PARTS = {"rig_pedal": "pedal", "rig_handlebar": "handlebar", "platform": "platform"}
"""The summary's entries of the rig's units and the motion platform, as a review names them."""


def fidelity_rows(summary: Mapping[str, Any]) -> list[list[str]]:
    """How faithfully the rig's units and the platform rendered the model: every numeric
    measure of their summary entries (units as the entries' field names and
    :class:`bikesim.rig.fidelity.Fidelity` say)."""
    rows = []
    for key, part in FIDELITY_PARTS.items():
        entry = summary.get(key)
        if not isinstance(entry, Mapping):
            continue
        unit = str(entry.get("unit", entry.get("kind", "—")))
        for measure, value in entry.items():
            if isinstance(value, bool) or not isinstance(value, int | float):
                continue
            suffix = _fidelity_unit(part, measure)
            rows.append([part, unit, f"{measure} [{suffix}]" if suffix else measure, f"{value:.6g}"])
    return rows


DISPLAY_COLUMNS = ("rate [Hz]", "frames sent", "dropped", "drawn", "skipped by server",
                   "drawn per s", "latency p50 [ms]", "p99 [ms]", "max [ms]")


def display_rows(summary: Mapping[str, Any]) -> list[list[str]]:
    """The participant's view of the trial (the summary's ``display`` section): the frames
    the loop sent, those the server did not take, those a renderer drew, and the latency
    from the loop to the screen; none when the trial had no view."""
    entry = summary.get("display")
    if not isinstance(entry, Mapping):
        return []

    def ms(key: str) -> str:
        value = entry.get(key)
        return "—" if value is None else f"{value:.1f}"

    return [[f"{entry['rate_hz']:.1f}", str(entry["frames_sent"]), str(entry["frames_dropped"]),
             str(entry["frames_drawn"]), str(entry["frames_skipped_by_server"]),
             f"{entry['fps']:.1f}", ms("latency_p50_ms"), ms("latency_p99_ms"),
             ms("latency_max_ms")]]


FOLDER_COLUMNS = ("experiment", "participant", "trial")
"""The first cells of a folder's rows; each measure of the trials' studies follows, then
:data:`PLAN_CELLS`."""


def folder_measures(metadatas: Iterable[Mapping[str, str]]) -> list[MeasureName]:
    """The measures a folder's table prints: every one the trials' studies report, in the
    order the first trial that reports it lists them."""
    measures: list[MeasureName] = []
    for metadata in metadatas:
        measures += [name for name in file_measures(metadata) if name not in measures]
    return measures


def folder_columns(measures: Sequence[MeasureName]) -> tuple[str, ...]:
    """The headers of :func:`folder_row`'s cells."""
    return (*FOLDER_COLUMNS, *(MEASURE_CELLS[name][0] for name in measures), *PLAN_CELLS)


def folder_row(metadata: Mapping[str, str], summary: Mapping[str, Any],
               measures: Sequence[MeasureName] = DEFAULT_MEASURES) -> list[str]:
    """One trial of a folder, in :func:`folder_columns` order; per-lane measures as
    ``lane value`` pairs in crossing order."""
    return [metadata.get("experiment", "?"), metadata.get("participant", "?"),
            metadata.get("trial_index", "?"), *(MEASURE_CELLS[name][1](summary) for name in measures),
            *plan_cells(metadata)]
