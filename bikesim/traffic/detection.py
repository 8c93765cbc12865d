"""Event detection: the bicycle starting, entering and leaving lanes, collisions, and how
close it came to the traffic."""

from __future__ import annotations

import math
from collections.abc import Sequence

from bikesim.foundation.frames import TrafficFrame
from bikesim.foundation.geometry import Footprint, LaneCrossing, footprints_overlap, sumo_angle_to_heading
from bikesim.foundation.signal_names import BIKE_HEADING, BIKE_S, BIKE_SPEED, BIKE_X, BIKE_Y, TRAFFIC_FRAME
from bikesim.sim.component import Component, QuietLimits, TrialContext
from bikesim.sim.events import crossing_stamp_ns
from bikesim.sim.phases import lane_phase
from bikesim.traffic.proximity import ProximityMeter

MOVING_SPEED = 0.1
"""m/s; the bicycle has started once its speed exceeds this (DESIGN.md, start delay)."""


class CrossingDetector(Component):
    """Turns the bicycle's and the traffic's states into trial events and phases.

    Lane entry is the bicycle's front crossing a lane's near edge; lane exit is
    its rear crossing the far edge; both are interpolated inside the tick.
    Collisions are overlaps of oriented footprints, checked whenever the
    traffic has a state at the same time as the bicycle; at those times too,
    once the bicycle moves, the minimum distance and time-to-collision per lane
    are updated (:class:`~bikesim.traffic.proximity.ProximityMeter`) and recorded at
    the end as one ``closest_approach`` event per lane.
    """

    role = "event_detection"
    name = "detector"
    watches_quietly = True
    reads = (BIKE_S, BIKE_SPEED, BIKE_X, BIKE_Y, BIKE_HEADING, TRAFFIC_FRAME)

    def __init__(self, crossings: Sequence[LaneCrossing], bike_length: float, bike_width: float,
                 period_s: float, *, vehicle_overhang: float = 0.0,
                 end_on_collision: bool = True) -> None:
        """``vehicle_overhang`` [m]: how far the widest vehicle reaches beyond its lane's edge;
        ``end_on_collision``: a collision ends the trial, or (False) is recorded, once per
        vehicle, while the trial goes on."""
        super().__init__(period_s)
        self.end_on_collision = end_on_collision
        self.crossings = tuple(crossings)
        self.bike_length = bike_length
        self.bike_width = bike_width
        # Vehicles keep to their lane centre, so no collision is possible unless
        # the bicycle reaches into the road (lanes plus any vehicle overhang).
        self._road_from = self.crossings[0].near_edge - vehicle_overhang
        self._road_to = self.crossings[-1].far_edge + vehicle_overhang
        # Per lane: the conflict point's lane position and path distance, and how
        # far along the lane one metre along the path goes (cosine of the angle).
        self._lane_frames: dict[str, tuple[float, float, float]] = {}
        for crossing in crossings:
            _x, _y, angle = crossing.centreline.pose_at(crossing.conflict_lane_pos)
            self._lane_frames[crossing.name] = (crossing.conflict_lane_pos, crossing.conflict,
                                                sumo_angle_to_heading(angle))
        self._bike_radius = 0.5 * math.hypot(bike_length, bike_width)

    def start(self, ctx: TrialContext) -> None:
        self.bus = ctx.bus
        self.resting = False
        self.events = ctx.events
        self.phases = ctx.phases
        self.dt_ns = ctx.clock.dt_ns
        self.proximity = ProximityMeter([c.name for c in self.crossings], self.bike_length,
                                        self.bike_width)
        self.moving = False
        self.collided: set[str] = set()
        self.next_entry = 0
        self.next_exit = 0
        self._entry_at = self.crossings[0].near_edge  # s at which the next lane is entered
        self._exit_at = self.crossings[0].far_edge  # rear position at which the next lane is left
        self.previous_s = self.bus[BIKE_S]
        self.previous_speed = self.bus[BIKE_SPEED]

    def step(self, tick: int) -> None:
        bus = self.bus
        s = bus[BIKE_S]
        s0 = self.previous_s
        if s == s0 and s <= self._road_from:
            self.set_resting(True)
            return  # waiting at the kerb: nothing to detect
        if self.resting:
            self.set_resting(False)
        speed = bus[BIKE_SPEED]
        if not self.moving and speed > MOVING_SPEED:
            self.moving = True
            when = crossing_stamp_ns(tick * self.dt_ns, (tick + 1) * self.dt_ns,
                                     self.previous_speed, speed, MOVING_SPEED)
            self.events.record("start_moving", when)
            self.phases.advance("moving", when)
        if s >= self._entry_at:
            if not self.moving:
                # Crept in below the moving threshold: it has started all the same.
                self.moving = True
                self.events.record("start_moving", (tick + 1) * self.dt_ns)
                self.phases.advance("moving", (tick + 1) * self.dt_ns)
            self._enter_lanes(tick, s0, s)
        rear = s - self.bike_length
        if rear >= self._exit_at and self._leave_lanes(tick, s0 - self.bike_length, rear):
            return
        self.previous_s, self.previous_speed = s, speed
        frame: TrafficFrame = bus[TRAFFIC_FRAME]
        if frame.stamp_ns != (tick + 1) * self.dt_ns or not self.moving:
            return
        heading = bus[BIKE_HEADING]
        ux, uy = math.cos(heading), math.sin(heading)
        half = 0.5 * self.bike_length
        bike: Footprint = (bus[BIKE_X] - half * ux, bus[BIKE_Y] - half * uy, heading,
                           self.bike_length, self.bike_width)
        self.proximity.observe(frame.stamp_ns, bike, (speed * ux, speed * uy), frame.vehicles)
        if self._road_from < s and rear < self._road_to:
            self._check_collisions(frame, bike)

    def quiet_limits(self) -> QuietLimits:
        """Between traffic frames a step has something to do only where the bicycle enters
        the next lane, leaves one, or starts moving; resting at the kerb, only once the
        bicycle's front has moved."""
        return QuietLimits(self._entry_at, self._exit_at, self.bike_length,
                           math.inf if self.moving else MOVING_SPEED, still=self.resting)

    def after_quiet(self) -> None:
        if not self.resting:  # a resting step keeps nothing
            self.previous_s, self.previous_speed = self.bus[BIKE_S], self.bus[BIKE_SPEED]

    def finish(self, ctx: TrialContext, end_tick: int) -> None:
        for lane in self.crossings:
            self.events.record("closest_approach", end_tick * self.dt_ns, lane=lane.name,
                               **self.proximity.lane_fields(lane.name))

    def _enter_lanes(self, tick: int, s0: float, s: float) -> None:
        crossings = self.crossings
        while self.next_entry < len(crossings) and s >= crossings[self.next_entry].near_edge:
            lane = crossings[self.next_entry]
            when = crossing_stamp_ns(tick * self.dt_ns, (tick + 1) * self.dt_ns, s0, s,
                                     lane.near_edge)
            self.events.record("lane_entry", when, lane=lane.name, lane_index=lane.index)
            self.phases.advance(lane_phase(lane.index), when)
            self.next_entry += 1
        self._entry_at = (crossings[self.next_entry].near_edge if self.next_entry < len(crossings)
                          else math.inf)

    def _leave_lanes(self, tick: int, rear0: float, rear: float) -> bool:
        """Record lane exits; True when the last lane is cleared."""
        crossings = self.crossings
        while self.next_exit < self.next_entry and rear >= crossings[self.next_exit].far_edge:
            lane = crossings[self.next_exit]
            when = crossing_stamp_ns(tick * self.dt_ns, (tick + 1) * self.dt_ns, rear0, rear,
                                     lane.far_edge)
            self.events.record("lane_exit", when, lane=lane.name, lane_index=lane.index)
            self.next_exit += 1
            if self.next_exit == len(crossings):
                self.phases.end("cleared", when)
                return True
        self._exit_at = crossings[self.next_exit].far_edge
        return False

    def _check_collisions(self, frame: TrafficFrame, bike: Footprint) -> None:
        bus = self.bus
        stamp_ns = frame.stamp_ns
        heading = bike[2]
        ux, uy = math.cos(heading), math.sin(heading)
        half = 0.5 * self.bike_length
        # Where the bicycle's centre lies along each lane: a vehicle whose centre is
        # further along the lane than both bounding radii cannot touch it, at any
        # crossing angle (along-lane distance never exceeds the true distance).
        centre_s = bus[BIKE_S] - half
        along_lane = {lane: lane_pos + (centre_s - path_s) * math.cos(heading - lane_heading)
                      for lane, (lane_pos, path_s, lane_heading) in self._lane_frames.items()}
        bike_radius = self._bike_radius
        for vehicle_id, _type, lane, x, y, angle, vehicle_speed, pos, length, width, _read in frame.vehicles:
            if abs(pos - 0.5 * length - along_lane[lane]) > 0.5 * (length + width) + bike_radius:
                continue
            vehicle_heading = sumo_angle_to_heading(angle)
            vx, vy = math.cos(vehicle_heading), math.sin(vehicle_heading)
            footprint: Footprint = (x - 0.5 * length * vx, y - 0.5 * length * vy,
                                    vehicle_heading, length, width)
            if vehicle_id not in self.collided and footprints_overlap(bike, footprint):
                speed = bus[BIKE_SPEED]
                relative = math.hypot(vehicle_speed * vx - speed * ux, vehicle_speed * vy - speed * uy)
                self.collided.add(vehicle_id)
                self.events.record("collision", stamp_ns, vehicle=vehicle_id, lane=lane,
                                   relative_speed=relative)
                if self.end_on_collision:
                    self.phases.end("collision", stamp_ns, f"hit by {vehicle_id}")
                    return
