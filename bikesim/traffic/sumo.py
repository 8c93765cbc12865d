"""The one adapter to SUMO, in process through libsumo.

libsumo runs one simulation per process and is not thread-safe; a second
``start`` would silently replace the first. :class:`SumoSimulation` is
therefore a context manager that refuses to start while another is open.

Time convention: after :meth:`SumoSimulation.step` has executed the SUMO step
at time ``t`` (``simulation.getTime()`` then reports ``t + step``), every state
read belongs to time ``t``; :meth:`step` returns ``t`` in integer nanoseconds.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from types import TracebackType
from typing import Any

import libsumo
from libsumo import _libsumo

from bikesim.errors import SumoAlreadyRunningError, SumoError

# Lane position only. Reading a variable from SUMO costs about as much per
# vehicle as SUMO's own step, and the rest follows exactly: x, y and angle from
# the lane position and the network geometry (geometry.LaneCentreline), and the
# speed from the distance moved in one step (SUMO's default Euler update).
LANE_POSITION = libsumo.VAR_LANEPOSITION
"""The key of a vehicle's lane position [m] in its subscription results."""
VEHICLE_VARIABLES = (LANE_POSITION,)
# Speed mode 32: no safe-speed, acceleration, deceleration or right-of-way
# checks, so a vehicle keeps exactly the speed it is given (the non-yielding mode).
SPEED_MODE_KEEP_SPEED = 32
# Speed mode 31, SUMO's default: safe speed, acceleration and deceleration limits and
# right of way, so a vehicle brakes for one standing in its lane (the yielding mode).
SPEED_MODE_YIELD = 31
YIELDING_MIN_GAP = 2.5
"""m; SUMO's default standstill gap, kept by yielding vehicles: a car that has stopped for
the bicycle waits that far back, not touching it, and so cannot start into its rear."""
# moveToXY's keepRoute 2: place the vehicle at exactly the given point, on whichever
# lane is nearest (the hinted one when it fits), whatever its route.
_MOVE_ANYWHERE = 2

SUBLANE_RESOLUTION = "10"
"""m; SUMO's sublane width while the ego is in it (see :meth:`SumoSimulation.command`)."""

EGO_ID = "bikesim.ego"
"""The SUMO id of the rider's bicycle."""

_open_simulation: SumoSimulation | None = None

# The compiled calls behind libsumo's Python wrappers, for the per-step path.
# ``libsumo.simulationStep`` also runs traci's step listeners after the step; bikesim
# registers none, so the step itself is all it does here, and the wrapper's dispatch
# costs about as much per step as SUMO's own step once the last vehicle has gone.
_simulation_step = _libsumo.simulation_step
_simulation_time = _libsumo.simulation_getTime
_subscription_results = _libsumo.vehicle_getAllSubscriptionResults


def sumo_version() -> str:
    """SUMO's own version string, e.g. ``SUMO 1.28.0``."""
    return str(libsumo.getVersion()[1])


class SumoSimulation:
    """One SUMO run on ``net_file`` with step length ``step_ns`` [ns]."""

    def __init__(self, net_file: Path, step_ns: int, seed: int,
                 extra_options: Sequence[str] = (), *, report_collisions: bool = False) -> None:
        """``report_collisions``: SUMO detects collisions (:meth:`collisions`), with the
        lateral positions of its sublane model, which makes every step dearer."""
        if step_ns % 1_000_000:
            raise SumoError("SUMO's step length must be a whole number of milliseconds")
        self.net_file = net_file
        self.step_ns = step_ns
        self.seed = seed
        self.extra_options = tuple(extra_options)
        self.report_collisions = report_collisions
        self._ego: set[str] = set()

    def command(self) -> list[str]:
        return [
            "sumo", "--net-file", str(self.net_file),
            "--step-length", f"{self.step_ns / 1e9:.3f}",
            "--begin", "0",
            "--seed", str(self.seed),
            "--no-step-log", "true",
            "--no-warnings", "true",
            "--duration-log.disable", "true",
            "--time-to-teleport", "-1",
            # Collisions are detected geometrically by bikesim; SUMO must not
            # teleport or remove vehicles, which would break designed gaps. "warn"
            # detects and reports them only; "none" does not even look (cheaper).
            "--collision.action", "warn" if self.report_collisions else "none",
            # Only bodies touching are a collision, not a car closer than its minGap.
            "--collision.mingap-factor", "0",
            # Without SUMO's sublane model a vehicle fills its lane's width: a car
            # passing behind a bicycle whose rear is still in the lane's outer
            # strip would be a collision to SUMO. With it SUMO keeps the lateral
            # positions moveToXY gives and sees what the footprints see. Lateral
            # positions stay continuous whatever the resolution, which only sets
            # the lane-changing model's grid; one sublane per lane (a resolution
            # wider than any lane) costs least, and nobody changes lanes here.
            *(("--lateral-resolution", SUBLANE_RESOLUTION) if self.report_collisions else ()),
            # The speed is derived from the distance moved per step, which
            # holds for the Euler position update only.
            "--step-method.ballistic", "false",
            *self.extra_options,
        ]

    def __enter__(self) -> SumoSimulation:
        global _open_simulation
        if _open_simulation is not None or libsumo.simulation.isLoaded():
            raise SumoAlreadyRunningError(
                "a SUMO simulation is already running in this process; libsumo allows only one "
                "per process, so finish the current trial (or use one worker process per SUMO)"
            )
        try:
            libsumo.start(self.command())
        except libsumo.TraCIException as exc:
            raise SumoError(f"SUMO did not start: {exc}") from None
        _open_simulation = self
        delta_ns = round(libsumo.simulation.getDeltaT() * 1e9)
        if delta_ns != self.step_ns:
            self.__exit__(None, None, None)
            raise SumoError(f"SUMO runs with step {delta_ns} ns, the master expects {self.step_ns}")
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        global _open_simulation
        if _open_simulation is self:
            try:
                libsumo.close()
            finally:
                _open_simulation = None

    # --- setup -----------------------------------------------------------
    def define_vehicle_type(self, type_id: str, *, length: float, width: float,
                            colour: tuple[int, int, int], vehicle_class: str = "passenger",
                            min_gap: float = 0.0) -> None:
        """A vehicle type that drives exactly at its given speed; ``min_gap`` [m] is the
        standstill distance SUMO's car-following keeps to the vehicle ahead."""
        vt = libsumo.vehicletype
        vt.copy("DEFAULT_VEHTYPE", type_id)
        vt.setVehicleClass(type_id, vehicle_class)
        vt.setLength(type_id, length)
        vt.setWidth(type_id, width)
        vt.setColor(type_id, (*colour, 255))
        vt.setImperfection(type_id, 0.0)  # sigma = 0: no random dawdling
        vt.setSpeedFactor(type_id, 1.0)
        vt.setMaxSpeed(type_id, 100.0)
        # A short minGap and tau let SUMO insert vehicles at designed gaps far
        # below its default insertion headway (~1.5 s); speed mode 32 keeps the
        # car-following model from acting on them afterwards.
        vt.setMinGap(type_id, min_gap)
        vt.setTau(type_id, 0.01)

    def add_route(self, route_id: str, edges: Sequence[str]) -> None:
        libsumo.route.add(route_id, list(edges))

    def add_vehicle(self, vehicle_id: str, *, route_id: str, type_id: str, depart_step: int,
                    depart_pos: float, speed: float, lane_index: int = 0,
                    speed_mode: int = SPEED_MODE_KEEP_SPEED) -> None:
        """Queue a vehicle to be inserted at SUMO step ``depart_step`` and keep ``speed``
        (exactly, at speed mode 32; as far as traffic allows, at 31)."""
        depart = depart_step * self.step_ns / 1e9
        libsumo.vehicle.add(vehicle_id, route_id, type_id, depart=f"{depart:.3f}",
                            departLane=str(lane_index), departPos=repr(depart_pos),
                            departSpeed=repr(speed))
        libsumo.vehicle.setSpeedMode(vehicle_id, speed_mode)
        libsumo.vehicle.setLaneChangeMode(vehicle_id, 0)
        libsumo.vehicle.setSpeed(vehicle_id, speed)

    def define_ego_type(self, type_id: str, *, length: float, width: float) -> None:
        """The rider's bicycle: SUMO class bicycle, ``length`` along the lane it is on and
        ``width`` across it [m] (SUMO's vehicles are rectangles aligned with their lane)."""
        vt = libsumo.vehicletype
        vt.copy("DEFAULT_BIKETYPE", type_id)
        vt.setLength(type_id, length)
        vt.setWidth(type_id, width)
        vt.setMinGap(type_id, 0.0)
        vt.setColor(type_id, (0, 160, 80, 255))

    def place_ego(self, type_id: str, route_id: str, x: float, y: float, angle_deg: float,
                  edge: str, lane_index: int) -> None:
        """Put the rider's bicycle with its front at (x, y) [m], SUMO angle ``angle_deg``,
        on lane ``lane_index`` of ``edge``; it is added on its first placement and SUMO
        applies the position at the next step."""
        if EGO_ID not in self._ego:
            libsumo.vehicle.add(EGO_ID, route_id, type_id, depart="now")
            libsumo.vehicle.setSpeedMode(EGO_ID, 0)
            self._ego.add(EGO_ID)
        libsumo.vehicle.moveToXY(EGO_ID, edge, lane_index, x, y, angle_deg, _MOVE_ANYWHERE)

    def remove_ego(self) -> None:
        """Take the rider's bicycle out of SUMO (it has left the road)."""
        if EGO_ID in self._ego:
            libsumo.vehicle.remove(EGO_ID)
            self._ego.discard(EGO_ID)

    def collisions(self) -> list[tuple[str, str, str, float]]:
        """(collider, victim, lane, position on the lane [m]) of the collisions SUMO
        detected in the last step (needs ``report_collisions``)."""
        return [(c.collider, c.victim, c.lane, float(c.pos))
                for c in libsumo.simulation.getCollisions()]

    # --- stepping --------------------------------------------------------
    def step(self) -> int:
        """Execute one SUMO step; returns the time [ns] the state now belongs to.

        The time is SUMO's own clock less one step (see the module doc), so an
        interrupted call can never leave bikesim counting steps SUMO did not take.
        """
        _simulation_step(0.0)
        return round(float(_simulation_time()) * 1e9) - self.step_ns

    def step_through(self, stamp_ns: int) -> int:
        """Execute SUMO's steps up to and including the one whose state belongs to
        ``stamp_ns`` [ns], in one call; returns the time [ns] the state now belongs to, as
        :meth:`step` does. SUMO runs the same steps as that many calls of :meth:`step`
        would; only the calls from Python are saved."""
        _simulation_step((stamp_ns + self.step_ns) / 1e9)
        return round(float(_simulation_time()) * 1e9) - self.step_ns

    def subscribe(self, vehicle_id: str) -> None:
        """Receive a vehicle's lane position every step."""
        libsumo.vehicle.subscribe(vehicle_id, VEHICLE_VARIABLES)

    def unsubscribe(self, vehicle_id: str) -> None:
        libsumo.vehicle.unsubscribe(vehicle_id)

    def subscription_results(self) -> dict[str, dict[int, Any]]:
        return _subscription_results()  # type: ignore[no-any-return]

    def sumo_time_ns(self) -> int:
        """SUMO's own clock, which runs one step ahead of the state (see module doc)."""
        return round(float(libsumo.simulation.getTime()) * 1e9)
