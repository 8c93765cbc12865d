"""Gap-controlled traffic as a lockstep component."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Literal, NamedTuple

from bikesim.errors import SumoError
from bikesim.foundation.frames import TrafficFrame
from bikesim.foundation.geometry import LaneCentreline, LaneCrossing
from bikesim.foundation.signal_names import (
    BIKE_HEADING,
    BIKE_S,
    BIKE_X,
    BIKE_Y,
    TRAFFIC_FRAME,
    TRAFFIC_RUN_OUT,
)
from bikesim.foundation.streams import VEHICLE_TYPES, PlannedVehicle
from bikesim.sim.clock import seconds_to_ns
from bikesim.sim.component import Component, TrialContext
from bikesim.sim.events import EventLog, crossing_stamp_ns
from bikesim.traffic.sumo import (
    EGO_ID,
    LANE_POSITION,
    SPEED_MODE_KEEP_SPEED,
    SPEED_MODE_YIELD,
    YIELDING_MIN_GAP,
    SumoSimulation,
)

INVALID_POSITION = -1e9
"""libsumo reports -2^30 for a subscribed vehicle that is not in the network."""

DOWNSTREAM_VIEW = 30.0
"""m; a vehicle whose rear is this far past its conflict point is no longer read or logged.

Reading a vehicle from SUMO costs about as much as SUMO's own step for it, and
once it has driven away from the crossing it matters to neither the rider, the
collision check nor the measures ("subscribe only what is needed, near the
conflict points").
"""

READ_MARGIN = 5.0
"""m; a non-yielding vehicle is read from SUMO from this far before its front reaches its
conflict point until this far after its rear has left it (at least two steps' travel
either side, so that both crossings are interpolated between positions SUMO reported).

Elsewhere its lane position is the one its design gives at that step: at speed mode 32
SUMO moves it by exactly its speed times the step from its insertion on (the two agree
to 1e-10 m over thousands of steps), and every first read checks that they agree
(:data:`PREDICTION_TOLERANCE`). Where it meets the rider's path, what the arrivals,
passes and any contact are measured from, it is SUMO's position.
"""

PREDICTION_TOLERANCE = 1e-6
"""m; how far SUMO's lane position of a vehicle may be from its design's when first read."""

EPILOGUE_LIMIT_NS = 60_000_000_000
"""After a trial ends, traffic runs on until every vehicle has passed: for at most 60 s
past the later of the trial's end and the last designed pass, so that a vehicle held up
(yielding traffic) is still waited for, and a trial that ends long before its last designed
vehicle (validation keeps every designed pass within the timeout) still sees them all."""


class _StaticVehicle(NamedTuple):
    """What never changes about a planned vehicle while it drives (SI units)."""

    vehicle_id: str
    lane: str
    conflict: float  # m along its lane
    length: float
    stream_index: int  # the vehicle's place in its lane's stream
    arrive: float  # s, designed
    passes: float  # s, designed
    vehicle_type: str
    width: float
    speed: float  # m/s, designed
    depart_pos: float  # m along its lane
    depart_step: int
    advance: float  # m per SUMO step at its speed
    drop_pos: float  # m; beyond this lane position its rear is DOWNSTREAM_VIEW past the conflict
    centreline: LaneCentreline


def vehicle_type_id(vehicle_type: str, length: float, width: float) -> str:
    # repr keeps every digit: two sizes that print alike under :g must not collide.
    return f"{vehicle_type}-{length!r}x{width!r}"


@dataclass(frozen=True, slots=True)
class Ego:
    """The rider's bicycle as a SUMO vehicle while it is on the road.

    ``mode``: ``non_yielding``, the designed vehicles ignore it and keep their exact
    arrivals; ``yielding``, they follow SUMO's car-following model and brake for it.
    ``length``/``width``: the bicycle's footprint [m].
    """

    mode: Literal["non_yielding", "yielding"]
    length: float
    width: float


EGO_TYPE = "bikesim.ego"
EGO_ROUTE = "route.ego"


def load_stream(simulation: SumoSimulation, crossings: Iterable[LaneCrossing],
                plan: Iterable[PlannedVehicle], *, yielding: bool = False) -> None:
    """Define the vehicle types and routes and queue every planned vehicle in SUMO; with
    ``yielding`` they follow SUMO's car-following model instead of their exact speeds."""
    vehicles = sorted(plan, key=lambda v: (v.depart_step, -v.depart_pos))
    by_lane = {crossing.name: crossing for crossing in crossings}
    for vehicle_type, length, width in sorted({(v.vehicle_type, v.length, v.width)
                                               for v in vehicles}):
        simulation.define_vehicle_type(vehicle_type_id(vehicle_type, length, width),
                                       length=length, width=width,
                                       colour=VEHICLE_TYPES[vehicle_type].colour,
                                       min_gap=YIELDING_MIN_GAP if yielding else 0.0)
    for crossing in by_lane.values():
        simulation.add_route(f"route.{crossing.name}", [crossing.sumo_edge])
    for vehicle in vehicles:
        simulation.add_vehicle(vehicle.vehicle_id, route_id=f"route.{vehicle.lane}",
                               type_id=vehicle_type_id(vehicle.vehicle_type, vehicle.length,
                                                       vehicle.width),
                               depart_step=vehicle.depart_step, depart_pos=vehicle.depart_pos,
                               speed=vehicle.speed,
                               lane_index=by_lane[vehicle.lane].sumo_lane_index,
                               speed_mode=SPEED_MODE_YIELD if yielding else SPEED_MODE_KEEP_SPEED)


class GapControlledTraffic(Component):
    """SUMO vehicles inserted so that they meet the conflict points at designed times.

    Each step it reads, through one subscription call, every vehicle near its
    conflict point (every vehicle, when they yield: see :data:`READ_MARGIN`),
    detects arrivals and passes at the conflict points (interpolated inside the
    SUMO step) and publishes a :class:`TrafficFrame` of every vehicle as
    ``traffic.frame``.

    With an :class:`Ego`, the rider's bicycle is a SUMO vehicle (class bicycle)
    from the moment its front enters the road until its rear leaves it: before
    each SUMO step it is placed at the bicycle's pose, on the lane under its
    centre, as a box as long as the footprint's extent along that lane (its
    width, crossing at right angles) and as wide as its extent across it.
    When the simulation reports collisions (the experiment's ``traffic.witness``),
    SUMO's own, recorded as ``sumo_collision`` events, go beside bikesim's
    geometric ones.

    ``held``: SUMO runs from the trial's start but no vehicle is inserted until
    :meth:`release`, which times the whole stream from that moment (a real-time trial's
    start rule).

    After the trial it runs on until every planned vehicle has passed (:meth:`finish`);
    with ``keeps_run_out`` every frame of that run-out, rows and all, is put on the bus
    as the list ``traffic.run_out`` for the recorder, so that the file holds the
    positions every achieved gap is measured from.
    """

    role = "traffic"
    name = "traffic"
    writes = (TRAFFIC_FRAME, TRAFFIC_RUN_OUT)

    def __init__(self, simulation: SumoSimulation, crossings: Sequence[LaneCrossing],
                 plan: Sequence[PlannedVehicle], *, ego: Ego | None = None,
                 keeps_run_out: bool = False, held: bool = False) -> None:
        super().__init__(simulation.step_ns / 1e9)
        self.simulation = simulation
        self.ego = ego
        self.keeps_run_out = keeps_run_out
        if ego is not None:
            self.reads = (BIKE_S, BIKE_X, BIKE_Y, BIKE_HEADING)
        self.crossing_order = tuple(crossings)
        self.crossings = {c.name: c for c in crossings}
        self.held = held
        self.released_step: int | None = None
        self._departures: dict[int, list[_StaticVehicle]] = {}
        self._reads_from: dict[int, list[str]] = {}
        self._reads_until: dict[int, list[str]] = {}
        if held:
            self.plan = {vehicle.vehicle_id: vehicle for vehicle in plan}  # timed at release
        else:
            self._index(plan)
        self._in_network: list[_StaticVehicle] = []  # inserted, not yet dropped, in that order
        self._read: set[str] = set()  # subscribed to now
        self._previous_pos: dict[str, float] = {}  # the last SUMO reading of each read vehicle
        self._ego_on_road = False
        self.steps_taken = 0

    def _index(self, plan: Sequence[PlannedVehicle]) -> None:
        """Index ``plan``'s insertions and reads by SUMO step."""
        self.plan = {vehicle.vehicle_id: vehicle for vehicle in plan}
        crossings = self.crossing_order
        ego = self.ego
        simulation = self.simulation
        conflict = {c.name: c.conflict_lane_pos for c in crossings}
        step_s = simulation.step_ns / 1e9
        # What never changes about a vehicle, in the order the step loop unpacks it.
        static = {v.vehicle_id: _StaticVehicle(
            v.vehicle_id, v.lane, conflict[v.lane], v.length, v.index, v.arrive, v.passes,
            v.vehicle_type, v.width, v.speed, v.depart_pos, v.depart_step, v.speed * step_s,
            conflict[v.lane] + v.length + DOWNSTREAM_VIEW, self.crossings[v.lane].centreline)
            for v in plan}
        # SUMO inserts each vehicle exactly at its planned step (insertion
        # checks cannot fail at speed mode 32 with minGap 0), so the vehicles in
        # the network are known without asking SUMO for its departed list.
        self._departures.clear()
        self._reads_from.clear()
        self._reads_until.clear()
        predicts = ego is None or ego.mode == "non_yielding"
        for vehicle in plan:
            vehicle_id, depart = vehicle.vehicle_id, vehicle.depart_step
            self._departures.setdefault(depart, []).append(static[vehicle_id])
            # Every vehicle is read as it is inserted, which shows that SUMO inserted it
            # where and when its design says; one that yields, from then on.
            self._reads_from.setdefault(depart, []).append(vehicle_id)
            if predicts:
                first, last = _read_window(vehicle, conflict[vehicle.lane], step_s)
                if first > depart + 1:
                    self._reads_until.setdefault(depart, []).append(vehicle_id)
                    self._reads_from.setdefault(first, []).append(vehicle_id)
                self._reads_until.setdefault(last, []).append(vehicle_id)

    def release(self, sumo_step: int) -> None:
        """Start a held traffic's designed stream at ``sumo_step``, the SUMO step that
        executes now: every vehicle's insertion step, arrival and pass are the plan's plus
        that step's time, so the gaps are the designed ones to the step. Only a traffic
        made ``held``, once, and before that step has run."""
        if not self.held or self.released_step is not None:
            raise SumoError("only held traffic is released, and only once")
        self.released_step = sumo_step
        offset = sumo_step * self.simulation.step_ns / 1e9
        self._index([dataclasses.replace(v, depart_step=v.depart_step + sumo_step,
                                         arrive=v.arrive + offset, passes=v.passes + offset)
                     for v in self.plan.values()])
        load_stream(self.simulation, self.crossings.values(), self.plan.values(),
                    yielding=self.ego is not None and self.ego.mode == "yielding")

    def start(self, ctx: TrialContext) -> None:
        self.bus = ctx.bus
        self.events: EventLog = ctx.events
        self._dt_ns = ctx.clock.dt_ns
        ego = self.ego
        if not self.held:
            load_stream(self.simulation, self.crossings.values(), self.plan.values(),
                        yielding=ego is not None and ego.mode == "yielding")
        if ego is not None:
            self._start_ego(ego)
        self.run_out: list[TrafficFrame] = []
        self.bus[TRAFFIC_RUN_OUT] = self.run_out
        # SUMO's first step executes time 0 and inserts the vehicles departing then.
        self.step(-1)

    def step(self, tick: int) -> None:
        if self.ego is not None:
            self._place_ego()
        self.bus[TRAFFIC_FRAME] = self._advance(expected_ns=(tick + 1) * self._dt_ns)
        if self._ego_on_road and self.simulation.report_collisions:
            self._record_sumo_collisions()

    def _start_ego(self, ego: Ego) -> None:
        first = self.crossing_order[0]
        sine = first.crossing_sine
        cosine = math.sqrt(max(0.0, 1.0 - sine * sine))
        along, across = (ego.length * cosine + ego.width * abs(sine),
                         ego.length * abs(sine) + ego.width * cosine)
        self.simulation.define_ego_type(EGO_TYPE, length=along, width=across)
        self.simulation.add_route(EGO_ROUTE, [first.sumo_edge])
        self._ego_half_along = 0.5 * along
        self._road = (first.near_edge, self.crossing_order[-1].far_edge)
        # Each lane's direction at its conflict point: the ego's SUMO front lies half
        # its along-lane extent downstream of the footprint's centre.
        self._lane_directions: dict[str, tuple[float, float, float]] = {}
        for crossing in self.crossing_order:
            _x, _y, angle = crossing.centreline.pose_at(crossing.conflict_lane_pos)
            heading = math.radians(90.0 - angle)
            self._lane_directions[crossing.name] = (math.cos(heading), math.sin(heading), angle)
        self._sumo_collided: set[str] = set()

    def _place_ego(self) -> None:
        bus = self.bus
        ego = self.ego
        assert ego is not None
        front = bus[BIKE_S]
        road_from, road_to = self._road
        if front <= road_from or front - ego.length >= road_to:
            if self._ego_on_road:
                self.simulation.remove_ego()
                self._ego_on_road = False
            return
        heading = bus[BIKE_HEADING]
        half = 0.5 * ego.length
        centre_x = bus[BIKE_X] - half * math.cos(heading)
        centre_y = bus[BIKE_Y] - half * math.sin(heading)
        centre_s = front - half
        lane = next((c for c in self.crossing_order if centre_s < c.far_edge),
                    self.crossing_order[-1])
        dx, dy, angle = self._lane_directions[lane.name]
        reach = self._ego_half_along
        self.simulation.place_ego(EGO_TYPE, EGO_ROUTE, centre_x + reach * dx, centre_y + reach * dy,
                                  angle, lane.sumo_edge, lane.sumo_lane_index)
        self._ego_on_road = True

    def _record_sumo_collisions(self) -> None:
        stamp = self.bus[TRAFFIC_FRAME].stamp_ns
        for collider, victim, lane_id, _pos in self.simulation.collisions():
            if EGO_ID not in (collider, victim):
                continue
            other = victim if collider == EGO_ID else collider
            if other in self._sumo_collided:
                continue
            self._sumo_collided.add(other)
            lane = self.plan[other].lane if other in self.plan else lane_id
            self.events.record("sumo_collision", stamp, vehicle=other, lane=lane,
                               sumo_lane=lane_id)

    def _advance(self, expected_ns: int, *, rows: bool = True) -> TrafficFrame:
        """Step SUMO, detect arrivals and passes; the frame, with a row per vehicle if ``rows``."""
        sim = self.simulation
        step_ns = sim.step_ns
        stamp = sim.step()
        self.steps_taken += 1
        if stamp != expected_ns:
            raise SumoError(f"SUMO's clock shows its state at {stamp} ns but the master is at "
                            f"{expected_ns} ns")
        step = stamp // step_ns
        in_network = self._in_network
        in_network.extend(self._departures.pop(step, ()))
        read = self._read
        for vehicle_id in self._reads_from.pop(step, ()):
            sim.subscribe(vehicle_id)
            read.add(vehicle_id)
        results = sim.subscription_results() if read else {}
        frame = TrafficFrame(stamp)
        vehicle_rows = frame.vehicles
        previous_stamp = stamp - step_ns
        step_s = step_ns / 1e9
        previous_pos = self._previous_pos
        record = self.events.record
        gone: list[_StaticVehicle] = []
        for vehicle in in_network:
            (vehicle_id, lane, conflict, length, index, arrive, passes, vehicle_type, width,
             planned_speed, depart_pos, depart_step, advance, drop_pos, centreline) = vehicle
            values = results.get(vehicle_id) if results else None
            if values is None:
                # Not near its conflict point: where its design puts it (READ_MARGIN).
                pos = depart_pos + advance * (step - depart_step)
                speed = planned_speed
            else:
                pos = values[LANE_POSITION]
                before = previous_pos.get(vehicle_id)
                if before is None:
                    self._check_first_reading(vehicle_id, pos, depart_pos + advance * (step - depart_step))
                    # Until now it moved as designed: one step earlier it was speed·step back.
                    before = depart_pos + advance * (step - 1 - depart_step)
                # SUMO's (default, Euler) update moves a vehicle by its new speed
                # times the step, so the speed is exactly the distance per step.
                speed = (pos - before) / step_s
                previous_pos[vehicle_id] = pos
                if before < conflict <= pos:
                    when = crossing_stamp_ns(previous_stamp, stamp, before, pos, conflict)
                    frame.arrivals.append((lane, vehicle_id, when))
                    record("vehicle_arrive", when, lane=lane, vehicle=vehicle_id, index=index,
                           designed=arrive)
                if before - length < conflict <= pos - length:
                    when = crossing_stamp_ns(previous_stamp, stamp, before - length,
                                             pos - length, conflict)
                    frame.passes.append((lane, vehicle_id, when))
                    record("vehicle_pass", when, lane=lane, vehicle=vehicle_id, index=index,
                           designed=passes)
            if pos > drop_pos:
                gone.append(vehicle)
                continue
            if not rows:
                continue
            line = centreline.straight
            if line is None:
                x, y, angle = centreline.pose_at(pos)
            else:
                x0, y0, dx, dy, angle = line
                x, y = x0 + dx * pos, y0 + dy * pos
            vehicle_rows.append((vehicle_id, vehicle_type, lane, x, y, angle, speed, pos, length,
                                 width, values is not None))
        for vehicle_id in self._reads_until.pop(step, ()):
            self._stop_reading(vehicle_id)
        for vehicle in gone:
            in_network.remove(vehicle)
            self._stop_reading(vehicle.vehicle_id)
        return frame

    def _check_first_reading(self, vehicle_id: str, pos: float, designed: float) -> None:
        if pos < INVALID_POSITION:
            raise SumoError(f"SUMO did not insert vehicle {vehicle_id} at its planned step; its "
                            f"designed arrival cannot be met")
        if abs(pos - designed) > PREDICTION_TOLERANCE:
            raise SumoError(f"SUMO has vehicle {vehicle_id} at lane position {pos!r} m where its "
                            f"design puts it at {designed!r} m: it was inserted late or did not "
                            f"keep its planned speed, and its designed arrival cannot be met")

    def _stop_reading(self, vehicle_id: str) -> None:
        if vehicle_id in self._read:
            self.simulation.unsubscribe(vehicle_id)
            self._read.discard(vehicle_id)
            del self._previous_pos[vehicle_id]

    def finish(self, ctx: TrialContext, end_tick: int) -> None:
        """Run traffic on until every planned vehicle has passed its conflict point.

        The measures need arrivals after the rider has gone: time to spare ends
        with the vehicle that closes the accepted gap, and every designed gap is
        logged beside the achieved one. The run-out stops at :data:`EPILOGUE_LIMIT_NS`. Each of
        its frames holds the vehicles not yet passed, and goes to ``traffic.run_out``
        when the run-out is kept (the bus's ``traffic.frame`` stays the trial's last).
        """
        if ctx.phases.outcome == "aborted":
            return  # the trial failed: do not keep driving a simulation in an unknown state
        if self.held and self.released_step is None:
            return  # the trial ended before its traffic started: no vehicle to wait for
        if self._ego_on_road:
            # The trial is over; a bicycle left standing would hold up yielding traffic.
            self.simulation.remove_ego()
            self._ego_on_road = False
        end_ns = ctx.clock.stamp_ns(end_tick)
        passed = {event.data["vehicle"] for event in self.events.of_kind("vehicle_pass")}
        waiting = set(self.plan) - passed
        # Only arrivals and passes still count, so vehicles that have passed are no
        # longer followed (nor logged).
        self._forget(passed)
        stamp = self.bus[TRAFFIC_FRAME].stamp_ns
        keeps = self.keeps_run_out
        last_designed_pass_ns = max((seconds_to_ns(self.plan[v].passes) for v in waiting), default=0)
        limit_ns = max(end_ns, last_designed_pass_ns) + EPILOGUE_LIMIT_NS
        while waiting and stamp < limit_ns:
            if not keeps and not self._read:
                stamp = self._run_unread(stamp, limit_ns)
                if stamp >= limit_ns:
                    break
            frame = self._advance(expected_ns=stamp + self.simulation.step_ns, rows=keeps)
            if keeps:
                self.run_out.append(frame)
            stamp = frame.stamp_ns
            passed_now = {vehicle for _lane, vehicle, _when in frame.passes}
            waiting -= passed_now
            self._forget(passed_now)

    def _run_unread(self, stamp: int, limit_ns: int) -> int:
        """Step SUMO on from the state at ``stamp`` [ns], in one call, through every step
        before the next at which a vehicle is inserted or read, or through the first at or
        past ``limit_ns`` if that comes sooner; the time the state then belongs to.

        Only while no vehicle is read and no frame is kept: each of those steps would read
        nothing, detect nothing and build no row, so SUMO runs the same steps and nothing
        bikesim keeps changes but the calls saved. A vehicle that its design has taken past
        its drop position in the meantime is dropped at the next step, unread either way.
        """
        step_ns = self.simulation.step_ns
        current = stamp // step_ns
        last = -(-limit_ns // step_ns)  # the run-out's last step, if no vehicle stops it
        upcoming = [step for step in (*self._reads_from, *self._departures) if step > current]
        through = min(min(upcoming) - 1, last) if upcoming else last
        if through <= current:
            return stamp
        reached = self.simulation.step_through(through * step_ns)
        if reached != through * step_ns:
            raise SumoError(f"SUMO's clock shows its state at {reached} ns after stepping "
                            f"through {through * step_ns} ns")
        self.steps_taken += through - current
        for step in [step for step in self._reads_until if current < step <= through]:
            del self._reads_until[step]  # none of them is read now
        return reached

    def _forget(self, vehicles: set[str]) -> None:
        """Stop reading and following ``vehicles``."""
        if not vehicles:
            return
        for vehicle_id in vehicles:
            self._stop_reading(vehicle_id)
        self._in_network = [v for v in self._in_network if v.vehicle_id not in vehicles]


def _read_window(vehicle: PlannedVehicle, conflict: float, step_s: float) -> tuple[int, int]:
    """The first and the last SUMO step at which a non-yielding ``vehicle`` is read: from
    :data:`READ_MARGIN` (or two steps' travel, if more) before its front reaches
    ``conflict`` [m along its lane] until as far past the step its rear leaves it."""
    advance = vehicle.speed * step_s  # m per step
    margin = max(READ_MARGIN, 2.0 * advance)
    first = vehicle.depart_step + math.floor((conflict - margin - vehicle.depart_pos) / advance)
    last = vehicle.depart_step + math.ceil(
        (conflict + vehicle.length + margin - vehicle.depart_pos) / advance)
    return first, last
