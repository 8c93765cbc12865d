"""The channels of a trial file and the JSON Schema of each (DESIGN.md, MCAP contract)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from bikesim.foundation.frames import VEHICLE_FIELDS


@dataclass(frozen=True, slots=True)
class ChannelSpec:
    topic: str
    schema_name: str
    schema: dict[str, Any]


def _number(description: str) -> dict[str, Any]:
    return {"type": "number", "description": description}


def number_array(description: str, length: int | None = None) -> dict[str, Any]:
    """An array of numbers, of exactly ``length`` items if given."""
    schema: dict[str, Any] = {"type": "array", "items": {"type": "number"}, "description": description}
    if length is not None:
        schema["minItems"] = schema["maxItems"] = length
    return schema


def object_schema(name: str, properties: dict[str, Any], *, required: bool = True,
            additional: bool = False, optional: dict[str, Any] | None = None) -> dict[str, Any]:
    schema: dict[str, Any] = {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": name,
        "type": "object",
        "properties": {**properties, **(optional or {})},
        "additionalProperties": additional,
    }
    if required:
        schema["required"] = list(properties)
    return schema


TRIAL_EVENTS = ChannelSpec("/trial/events", "bikesim.TrialEvent", object_schema(
    "bikesim.TrialEvent",
    {
        "kind": {"type": "string", "description": "phase, vehicle_arrive, vehicle_pass, "
                 "gap_presented, decision, start_moving, lane_entry, lane_exit, collision, "
                 "sumo_collision, closest_approach, sync_flip (the view's photodiode patch)"},
        "t": _number("event time since the trial started [s], interpolated inside the step"),
    },
    additional=True,
) | {
    # What the review reads of a vehicle's arrival or pass, and of the bicycle entering or
    # leaving a lane, is there whenever the kind says so.
    "allOf": [
        {"if": {"properties": {"kind": {"enum": ["vehicle_arrive", "vehicle_pass"]}}},
         "then": {"required": ["lane", "vehicle", "index"],
                  "properties": {"lane": {"type": "string"}, "vehicle": {"type": "string"},
                                 "index": {"type": "integer", "description": "the vehicle's "
                                           "place in its lane's stream, from 0"}}}},
        {"if": {"properties": {"kind": {"enum": ["lane_entry", "lane_exit"]}}},
         "then": {"required": ["lane"], "properties": {"lane": {"type": "string"}}}},
    ],
})

def _seconds_or_null(description: str = "[s]") -> dict[str, Any]:
    return {"type": ["number", "null"], "description": description}


def _part(properties: dict[str, Any], *, nullable: bool = False) -> dict[str, Any]:
    """An object nested in a message (or null), with at least ``properties``."""
    return {"type": ["object", "null"] if nullable else "object", "properties": properties,
            "required": list(properties)}


# The summary's fields that `bikesim review`, its plot and its tables read: a file is checked
# against them when it is opened. Other fields may follow; they are not read.
_CLOSEST = _part({"value": _number("[m] or [s]"), "t": _number("when [s]"),
                  "vehicle": {"type": "string"}}, nullable=True)
_ACCEPTED = _part({
    "kind": {"enum": ["lag", "gap"]},
    "index": {"type": ["integer", "null"], "description": "the gap's index in the lane's gaps "
              "(null for the lag)"},
    "designed": _seconds_or_null("designed size [s] (null for the open gap after the last vehicle)"),
    "achieved": _seconds_or_null("achieved size [s]"),
}, nullable=True)
_COLLISION = {**_part({"kind": {"type": "string"}, "t": _number("[s]")}),
              "properties": {"kind": {"type": "string"}, "t": _number("[s]"),
                             "vehicle": {"type": "string"}, "lane": {"type": "string"},
                             "relative_speed": {"type": ["number", "null"],
                                                "description": "[m/s]"}}}
_LANE_SUMMARY = _part({
    "lane": {"type": "string"},
    "index": {"type": "integer", "description": "the lane's place in crossing order, from 0"},
    "gap_definition": {"type": "string"},
    "lag": _part({"designed": _number("[s]"), "achieved": _seconds_or_null()}),
    "gaps": _part({"designed": number_array("[s]"),
                   "achieved": {"type": "array", "items": _seconds_or_null()}}),
    "max_timing_error": _seconds_or_null(),
    "accepted": _ACCEPTED,
    "time_to_spare": _seconds_or_null(),
    "min_distance": _CLOSEST,
    "min_ttc": _CLOSEST,
})

TRIAL_SUMMARY = ChannelSpec("/trial/summary", "bikesim.TrialSummary", object_schema(
    "bikesim.TrialSummary",
    {
        "outcome": {"enum": ["cleared", "collision", "timeout", "aborted"]},
        "reason": {"type": "string"},
        "duration": _number("trial duration [s]"),
        "lanes": {"type": "array", "items": _LANE_SUMMARY,
                  "description": "per-lane design and measures, in crossing order"},
        "accepted_gap": {**_ACCEPTED, "required": ["lane", *_ACCEPTED["required"]],
                         "properties": {"lane": {"type": "string"}, **_ACCEPTED["properties"]}},
        "start_delay": _seconds_or_null(),
        "crossing_time": _seconds_or_null(),
        "collision": {"type": ["object", "null"]},
    },
    additional=True,
    optional={
        "collisions": {"type": "array", "items": _COLLISION},
        "sumo_collisions": {"type": "array", "items": _COLLISION},
        "gaps_judged": {"type": "array", "items": _part({
            "size": _seconds_or_null("[s] (null: no vehicle closed it)"),
            "accepted": {"type": "boolean"}})},
        "decision": {"type": ["object", "null"], "properties": {"t": _number("[s]")},
                     "required": ["t"]},
    },
))

def _integer(description: str) -> dict[str, Any]:
    return {"type": "integer", "description": description}


def _boolean(description: str) -> dict[str, Any]:
    return {"type": "boolean", "description": description}


BIKE_STATE = ChannelSpec("/bike/state", "bikesim.BikeState", {
    **object_schema(
        "bikesim.BikeState",
        {
            "s": _number("front of the vehicle along the rider's path [m]"),
            "x": _number("front of the vehicle, SUMO x [m]"),
            "y": _number("front of the vehicle, SUMO y [m]"),
            "heading": _number("heading [rad], 0 = +x, counter-clockwise"),
            "speed": _number("[m/s]"),
            "accel": _number("[m/s²]"),
        },
        optional={
            # a bicycle
            "cadence": _number("crank speed at which the pedals engage the freewheel [rad/s]"),
            "crank_angle": _number("right crank from top dead centre [rad], in [0, 2π)"),
            "drive_force": _number("propulsive force at the road [N]"),
            # a leaning bicycle (Whipple model) or a motorcycle (Sharp's model)
            "lean": _number("lean (roll) [rad], positive to the right"),
            "steer": _number("steer [rad], positive to the right"),
            "lean_rate": _number("[rad/s]"),
            "steer_rate": _number("[rad/s]"),
            "yaw": _number("heading of the rear frame relative to the path [rad], positive right"),
            "offset": _number("rear contact to the right of the path [m]"),
            "steer_torque_required": _number("steer torque the rider applies, steered by angle [N·m]"),
            # a motorcycle (Arioui et al. 2010, eq. 36)
            "engine_rpm": _number("engine speed [rev/min]"),
            "gear": _integer("gear engaged (0: neutral)"),
            "clutch_locked": _boolean("the clutch is locked: the engine turns with the rear wheel"),
            "rear_wheel_speed": _number("rear wheel spin [rad/s]"),
        },
    ),
    # Each vehicle's own fields come all together: a message is a bicycle's or a motorcycle's.
    "oneOf": [
        {"required": ["cadence", "crank_angle", "drive_force"]},
        {"required": ["engine_rpm", "gear", "clutch_locked", "rear_wheel_speed", "lean", "steer",
                      "lean_rate", "steer_rate", "yaw", "offset"]},
    ],
})

RIDER_INPUT = ChannelSpec("/rider/input", "bikesim.RiderInput", {
    **object_schema(
        "bikesim.RiderInput",
        {},
        required=False,
        optional={
            # a cyclist
            "pedal_torque": _number("torque on the cranks [N·m]"),
            "front_brake_force": _number("front wheel's braking force at the road [N]"),
            "rear_brake_force": _number("rear wheel's braking force at the road [N]"),
            # a rider who balances a leaning bicycle or a motorcycle
            "steer_torque": _number("[N·m]"),
            "lean_torque": _number("upper-body lean torque [N·m]"),
            "upright_support": _boolean("holding the vehicle up (foot down)"),
            "steer_angle": _number("measured handlebar angle [rad]"),
            "steer_rate": _number("[rad/s]"),
            "steer_accel": _number("[rad/s²]"),
            # a motorcyclist's controls (Arioui et al. 2010)
            "throttle": _number("throttle opening [0..1]"),
            "front_brake": _number("front brake lever [0..1]"),
            "rear_brake": _number("rear brake pedal [0..1]"),
            "clutch": _number("clutch engagement [0..1], 1: lever released"),
            "gear": _integer("gear selected (0: neutral)"),
        },
    ),
    "oneOf": [
        {"required": ["pedal_torque", "front_brake_force", "rear_brake_force"]},
        {"required": ["throttle", "front_brake", "rear_brake", "clutch", "gear", "steer_torque",
                      "upright_support"]},
    ],
})

_VEHICLE_ROW = {
    "type": "array",
    "description": "one vehicle: " + ", ".join(VEHICLE_FIELDS),
    "prefixItems": [
        {"type": "string", "description": "SUMO vehicle id"},
        {"type": "string", "description": "vehicle type"},
        {"type": "string", "description": "scenario lane name"},
        _number("front bumper x [m]"),
        _number("front bumper y [m]"),
        _number("SUMO angle [deg], 0 = north, clockwise"),
        _number("speed [m/s]"),
        _number("front bumper position along the lane [m]"),
        _number("length [m]"),
        _number("width [m]"),
        _boolean("true: the lane position was read from SUMO at this step (x, y and angle follow "
                 "from it and the network's geometry, the speed from the distance moved since "
                 "the step before); false: it is where the vehicle's design puts it at this "
                 "step, while SUMO is not asked (away from its conflict point)"),
    ],
    "items": False,
    "minItems": len(VEHICLE_FIELDS),
}

TRAFFIC_VEHICLES = ChannelSpec("/traffic/vehicles", "bikesim.TrafficVehicles", object_schema(
    "bikesim.TrafficVehicles",
    {
        "t": _number("time of the SUMO state [s]; every SUMO state is logged, once, up to the "
                     "last designed vehicle's pass after the trial's end"),
        "vehicles": {"type": "array", "items": _VEHICLE_ROW},
    },
))

ALL_CHANNELS = (TRIAL_EVENTS, TRIAL_SUMMARY, BIKE_STATE, RIDER_INPUT, TRAFFIC_VEHICLES)
