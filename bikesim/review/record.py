"""A trial's measures as one flat row, from its metadata and summary: the columns of
``bikesim review``'s tables and of a batch's ``results.parquet`` alike.

Kept apart from :mod:`bikesim.review.folder` so that a batch worker, which builds a row per
trial, does not import pandas."""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from typing import Any

from bikesim.foundation.text import one_based
from bikesim.protocol.planning import plan_columns


def _smallest(values: Iterable[float | None]) -> float | None:
    present = [value for value in values if value is not None]
    return min(present) if present else None


def _largest(values: Iterable[float | None]) -> float | None:
    present = [value for value in values if value is not None]
    return max(present) if present else None


def _closest(lane: Mapping[str, Any], name: str) -> Mapping[str, Any]:
    value = lane.get(name)
    return value if isinstance(value, Mapping) else {}


def summary_record(meta: Mapping[str, str], summary: Mapping[str, Any]) -> dict[str, Any]:
    """One trial's measures as flat columns (SI units: s, m), from its ``trial`` metadata
    and its ``/trial/summary``.

    ``start_moving`` [s] is when the bicycle started moving, from the trial start (empty
    when it never did): at a kerb start, the time the rider waited. ``decision`` [s] is
    when the rider decided to go, from the trial start (empty when no decision was logged).
    ``time_to_spare``, ``min_distance`` and ``min_ttc`` are the smallest over the
    lanes, ``max_timing_error`` [s] the largest (empty when no designed lag or gap was
    reached); ``<measure>.<lane>`` columns give each lane's value, and
    ``min_distance_t.<lane>``/``min_distance_vehicle.<lane>`` (and the same for
    ``min_ttc``) when and with which vehicle it happened (its SUMO id, ``<lane>.NNN``, NNN
    its number from 1). ``accepted_gap_number`` is the accepted gap's number in its lane
    from 1, as the results table prints it (gap k closes at vehicle k + 1; empty for a lag).
    ``block`` … ``repetition`` and ``factor.<name>`` say where the trial comes from in its
    protocol (:func:`bikesim.protocol.planning.plan_columns`; empty in a file written before
    trial files recorded them).
    ``gaps_judged`` lists the size
    [s] of every gap presented before the bicycle started (NaN for one no vehicle
    closed) and ``gaps_accepted`` whether the rider took it
    (:func:`bikesim.foundation.measures.judged_gaps`): the data of a gap-acceptance analysis.
    """
    accepted = summary.get("accepted_gap") or {}
    decision = summary.get("decision")
    lanes = summary.get("lanes", [])
    record: dict[str, Any] = {
        "experiment": meta.get("experiment"),
        "participant": meta.get("participant"),
        "group": meta.get("participant_group") or None,
        "trial": int(meta["trial_index"]) if meta.get("trial_index", "").isdigit() else None,
        **plan_columns(meta),
        "outcome": summary.get("outcome"),
        "reason": summary.get("reason"),
        "duration": summary.get("duration"),
        "accepted_gap_lane": accepted.get("lane"),
        "accepted_gap_kind": accepted.get("kind"),
        "accepted_gap_number": None if accepted.get("index") is None else one_based(accepted["index"]),
        "accepted_gap_designed": accepted.get("designed"),
        "accepted_gap_achieved": accepted.get("achieved"),
        "start_delay": summary.get("start_delay"),
        "start_moving": summary.get("start_moving"),
        "decision": decision.get("t") if isinstance(decision, Mapping) else None,
        "crossing_time": summary.get("crossing_time"),
        "time_to_spare": _smallest(lane.get("time_to_spare") for lane in lanes),
        "min_distance": _smallest(_closest(lane, "min_distance").get("value") for lane in lanes),
        "min_ttc": _smallest(_closest(lane, "min_ttc").get("value") for lane in lanes),
        "max_timing_error": _largest(lane.get("max_timing_error") for lane in lanes),
        "collisions": len(summary.get("collisions", [])),
        "sumo_collisions": len(summary.get("sumo_collisions", [])),
        # Open-ended gaps (no vehicle came) have no size: NaN, so the list stays numeric.
        "gaps_judged": [math.nan if gap["size"] is None else gap["size"]
                        for gap in summary.get("gaps_judged", [])],
        "gaps_accepted": [bool(gap["accepted"]) for gap in summary.get("gaps_judged", [])],
    }
    for lane in lanes:
        name = lane["lane"]
        record[f"time_to_spare.{name}"] = lane.get("time_to_spare")
        record[f"max_timing_error.{name}"] = lane.get("max_timing_error")
        for measure in ("min_distance", "min_ttc"):
            closest = _closest(lane, measure)
            record[f"{measure}.{name}"] = closest.get("value")
            record[f"{measure}_t.{name}"] = closest.get("t")
            record[f"{measure}_vehicle.{name}"] = closest.get("vehicle")
    return record
