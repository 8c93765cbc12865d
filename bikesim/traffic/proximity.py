"""How close the bicycle came to the traffic: minimum distance and minimum time-to-collision.

Both are taken per lane over the crossing (from the bicycle starting to move to the
end of the trial), at every SUMO step, between the oriented footprints of the
bicycle and of each vehicle of that lane (DESIGN.md, Measures):

- **distance**: the shortest distance between the two footprints [m], 0 in contact;
- **time-to-collision**: the time until the footprints would overlap if both kept
  their current velocity and heading [s] (Hayward 1972's constant-velocity TTC),
  looked for up to :data:`TTC_HORIZON` ahead.

Cheap bounds on the footprints' bounding circles skip the exact computation for every
vehicle that cannot beat the lane's current minimum, which is almost all of them.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from bikesim.foundation.geometry import (
    Footprint,
    footprint_distance,
    sumo_angle_to_heading,
    time_to_overlap,
)

TTC_HORIZON = 10.0
"""s; a collision further ahead than this is not a conflict, whatever the speeds."""


@dataclass(slots=True)
class Minimum:
    """The smallest value seen so far, when [ns since the trial start] and with which vehicle."""

    value: float = math.inf
    stamp_ns: int = -1
    vehicle: str | None = None

    def as_fields(self, name: str) -> dict[str, Any]:
        found = math.isfinite(self.value)
        return {name: self.value if found else None,
                f"{name}_t": self.stamp_ns / 1e9 if found else None,
                f"{name}_vehicle": self.vehicle}


class ProximityMeter:
    """Per lane, the minimum distance and minimum time-to-collision to that lane's vehicles."""

    def __init__(self, lanes: Sequence[str], bike_length: float, bike_width: float,
                 horizon: float = TTC_HORIZON) -> None:
        self.distance = {lane: Minimum() for lane in lanes}
        self.ttc = {lane: Minimum() for lane in lanes}
        self.horizon = horizon
        self._bike_radius = 0.5 * math.hypot(bike_length, bike_width)
        # What follows from a row's SUMO angle and from its length and width alone, kept
        # per value seen: a lane has one angle per segment and a stream a few sizes, so
        # both stay small, and each is computed by the same operations as before.
        self._directions: dict[float, tuple[float, float, float]] = {}  # heading, cos, sin
        self._reaches: dict[tuple[float, float], float] = {}  # both bounding radii [m]

    def observe(self, stamp_ns: int, bike: Footprint, bike_velocity: tuple[float, float],
                vehicles: Sequence[tuple[Any, ...]]) -> None:
        """Take one SUMO step's vehicles (rows of ``VEHICLE_FIELDS``) into the minima."""
        bx, by = bike[0], bike[1]
        bvx, bvy = bike_velocity
        directions, reaches = self._directions, self._reaches
        distances, ttcs = self.distance, self.ttc
        for vehicle_id, _type, lane, x, y, angle, speed, _pos, length, width, _read in vehicles:
            direction = directions.get(angle)
            if direction is None:
                heading = sumo_angle_to_heading(angle)
                direction = directions[angle] = (heading, math.cos(heading), math.sin(heading))
            heading, ux, uy = direction
            # SUMO places a vehicle by its front bumper; the footprint is centred.
            cx, cy = x - 0.5 * length * ux, y - 0.5 * length * uy
            dx, dy = cx - bx, cy - by
            reach = reaches.get((length, width))
            if reach is None:
                reach = reaches[length, width] = self._bike_radius + 0.5 * math.hypot(length, width)
            centre_distance = math.hypot(dx, dy)
            clearance_bound = centre_distance - reach  # the footprints are at least this far apart
            vehicle: Footprint | None = None
            closest = distances[lane]
            if clearance_bound < closest.value:
                vehicle = (cx, cy, heading, length, width)
                distance = footprint_distance(bike, vehicle)
                if distance < closest.value:
                    closest.value, closest.stamp_ns, closest.vehicle = distance, stamp_ns, vehicle_id
            soonest = ttcs[lane]
            wx, wy = speed * ux - bvx, speed * uy - bvy
            if clearance_bound > 0.0:
                # The bounding circles first touch at τ solving |d + τ·w| = reach: a lower
                # bound on the footprints' TTC, and none at all if they never touch.
                approach = dx * wx + dy * wy
                w2 = wx * wx + wy * wy
                discriminant = approach * approach - w2 * (centre_distance**2 - reach * reach)
                if approach >= 0.0 or discriminant < 0.0 or w2 == 0.0:
                    continue
                earliest = (-approach - math.sqrt(discriminant)) / w2
                if earliest >= soonest.value or earliest > self.horizon:
                    continue
            if vehicle is None:
                vehicle = (cx, cy, heading, length, width)
            ttc = time_to_overlap(bike, bike_velocity, vehicle, (speed * ux, speed * uy), self.horizon)
            if ttc < soonest.value:
                soonest.value, soonest.stamp_ns, soonest.vehicle = ttc, stamp_ns, vehicle_id

    def lane_fields(self, lane: str) -> dict[str, Any]:
        """``min_distance``, ``min_ttc`` and their times and vehicles (None when none was seen)."""
        return {**self.distance[lane].as_fields("min_distance"), **self.ttc[lane].as_fields("min_ttc")}
