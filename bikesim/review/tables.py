"""One results row per trial, shared by ``bikesim run`` and ``bikesim review``."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from bikesim.foundation.text import one_based

RESULT_COLUMNS = ("trial", "outcome", "accepted gap (designed→achieved)", "start delay",
                  "crossing time", "time to spare", "closest: distance, TTC",
                  "max |achieved−designed|")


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


def _closest(lane: Mapping[str, Any]) -> str:
    distance, ttc = lane.get("min_distance"), lane.get("min_ttc")
    return (("—" if distance is None else f"{distance['value']:.2f} m") + " / "
            + ("—" if ttc is None else _seconds(ttc["value"], 2)))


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


def result_row(trial: int, summary: Mapping[str, Any]) -> list[str]:
    """The cells of one trial's results row, in :data:`RESULT_COLUMNS` order."""
    lanes = summary["lanes"]
    spare = ", ".join(f"{lane['lane']} {_seconds(lane['time_to_spare'], 2)}" for lane in lanes)
    closest = ", ".join(f"{lane['lane']} {_closest(lane)}" for lane in lanes)
    return [
        str(trial),
        summary["outcome"],
        _accepted(summary["accepted_gap"]),
        _seconds(summary["start_delay"]),
        _seconds(summary["crossing_time"]),
        spare,
        closest,
        timing_error(lanes),
    ]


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


FOLDER_COLUMNS = ("experiment", "participant", "trial", "outcome", "accepted gap (designed→achieved)",
                  "start delay", "crossing time", "time to spare", "min distance", "min TTC")


def folder_row(metadata: Mapping[str, str], summary: Mapping[str, Any]) -> list[str]:
    """One trial of a folder, in :data:`FOLDER_COLUMNS` order; per-lane measures as
    ``lane value`` pairs in crossing order."""
    lanes = summary["lanes"]

    def per_lane(cell: Any) -> str:
        return ", ".join(f"{lane['lane']} {cell(lane)}" for lane in lanes)

    def distance(lane: Mapping[str, Any]) -> str:
        value = lane.get("min_distance")
        return "—" if value is None else f"{value['value']:.2f} m"

    def ttc(lane: Mapping[str, Any]) -> str:
        value = lane.get("min_ttc")
        return "—" if value is None else _seconds(value["value"], 2)

    return [
        metadata.get("experiment", "?"),
        metadata.get("participant", "?"),
        metadata.get("trial_index", "?"),
        summary["outcome"],
        _accepted(summary["accepted_gap"]),
        _seconds(summary["start_delay"]),
        _seconds(summary["crossing_time"]),
        per_lane(lambda lane: _seconds(lane["time_to_spare"], 2)),
        per_lane(distance),
        per_lane(ttc),
    ]
