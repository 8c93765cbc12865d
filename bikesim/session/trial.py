"""The trial runner: wires one trial's components, runs the master, writes the file."""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import os
import tempfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
import orjson

import bikesim
from bikesim.errors import BikesimError
from bikesim.foundation.measures import compute_measures
from bikesim.foundation.network import read_lanes
from bikesim.foundation.signal_names import BIKE_LEAN, RIDER_STEER_TORQUE, RIG_PEDAL_SPEED, RIG_PEDAL_TORQUE
from bikesim.foundation.streams import PlannedVehicle, plan_stream
from bikesim.hil.component import LinkRider, RiderWiring
from bikesim.hil.pacing import Pacer, timing_channel
from bikesim.protocol.experiment import MotorcycleRiderSettings, RiderSettings
from bikesim.protocol.load import LoadedExperiment, TrialPlan
from bikesim.protocol.protocol import StartSettings
from bikesim.record.mcap import TrialWriter
from bikesim.record.recorder import LoggedObserver, SceneSetup, TrialRecorder
from bikesim.riders.critical_gap import CriticalGapParams, CriticalGapRider
from bikesim.riders.motorcycle_controls import LaunchCruise, PathSteering, StraightPath
from bikesim.riders.motorcycle_rider import CriticalGapMotorcyclist, MotorcyclistParams
from bikesim.rig.build import PEDAL_UNITS, build_handlebar, build_pedal, pedal_class
from bikesim.rig.component import RigHandlebar, RigPedal
from bikesim.rig.handlebars.dc_motor import Eq28Decomposition
from bikesim.rig.platform.component import PlatformComponent
from bikesim.session.control import SessionControl
from bikesim.session.start import (
    SIMULATED_START,
    START_WAIT_LIMIT,
    SYNTHETIC_START,
    TrialStartGate,
    start_at_once,
)
from bikesim.sim.clock import seconds_to_ns
from bikesim.sim.component import Component, TrialContext
from bikesim.sim.events import EventLog, EventQueue
from bikesim.sim.master import Master
from bikesim.sim.phases import PhaseMachine
from bikesim.sim.signals import SignalBus
from bikesim.traffic.component import Ego, GapControlledTraffic
from bikesim.traffic.detection import CrossingDetector
from bikesim.traffic.sumo import EGO_ID, SumoSimulation, sumo_version
from bikesim.traffic.witness import read_witness, witness_options
from bikesim.vehicles.bicycle import BicycleInputs, BicycleLongitudinal, WhippleBicycle
from bikesim.vehicles.lateral import WhippleLateral
from bikesim.vehicles.longitudinal import LongitudinalModel
from bikesim.vehicles.motorcycle_vehicle import MotorcycleVehicle


@dataclass(frozen=True)
class TrialResult:
    """What one trial produced: its summary, its file, and any error that aborted it."""

    plan: TrialPlan
    path: Path | None
    summary: dict[str, Any]
    error: BaseException | None
    sumo_steps: int
    ticks: int


def trial_seed(loaded: LoadedExperiment, participant_index: int, trial_index: int) -> list[int]:
    """Entropy of the trial's one random generator (DESIGN.md, Randomness)."""
    return [loaded.experiment.seed, participant_index, trial_index]


def planned_vehicles(loaded: LoadedExperiment, plan: TrialPlan) -> list[PlannedVehicle]:
    """Every vehicle of the trial with the SUMO insertion that realises its design."""
    step_ns = seconds_to_ns(loaded.experiment.traffic.step_length)
    return [vehicle for design in plan.designs for vehicle in plan_stream(
        design, loaded.scenario.crossing(design.lane).conflict_lane_pos, step_ns)]


def _bicycle(loaded: LoadedExperiment, rig: _Rig, *, by_angle: bool = False) -> BicycleLongitudinal:
    """The straight-line bicycle, or the leaning one when the experiment asks for it, driven
    through the rig's units when there are any; ``by_angle``: a leaning one steered by the
    bar's angle whatever the experiment says (a participant's hands are on a real bar)."""
    settings = loaded.experiment.bicycle
    if settings is None or loaded.bicycle is None:
        raise BikesimError("the experiment has no bicycle")
    dt = loaded.clock.dt
    inputs = rig.inputs()
    if loaded.lateral is None or settings.lateral is None:
        return BicycleLongitudinal(loaded.bicycle, loaded.scenario.path, dt, settings.integrator,
                                   inputs=inputs)
    # A handlebar unit measures the bar's angle, which steers the model.
    steer_input = "angle" if rig.handlebar is not None or by_angle else settings.lateral.steer_input
    return WhippleBicycle(loaded.bicycle, loaded.scenario.path, dt, WhippleLateral(loaded.lateral),
                          length=settings.length, steer_input=steer_input,
                          integrator=settings.integrator, inputs=inputs)


@dataclass(frozen=True)
class _Rig:
    """The experiment's rig units in the loop (either may be None)."""

    pedal: RigPedal | None
    handlebar: RigHandlebar | None

    def inputs(self) -> BicycleInputs:
        """The bus signals the bicycle reads through these units."""
        pedal, handlebar = self.pedal, self.handlebar
        rider = BicycleInputs()
        return BicycleInputs(
            pedal_torque=rider.pedal_torque if pedal is None else RIG_PEDAL_TORQUE,
            speed=RIG_PEDAL_SPEED if pedal is not None and pedal.speed_source else None,
            steer=rider.steer if handlebar is None else RigHandlebar.writes)

    @property
    def components(self) -> tuple[RigPedal | RigHandlebar, ...]:
        return tuple(unit for unit in (self.pedal, self.handlebar) if unit is not None)


def _rig(loaded: LoadedExperiment, rider_steers: bool) -> _Rig:
    """The pedal and handlebar units of the experiment's ``rig`` for the participant's
    bicycle (none without a rig section)."""
    settings = loaded.experiment.rig
    if settings is None or loaded.bicycle is None:
        return _Rig(None, None)
    dt = loaded.clock.dt
    pedal = None if settings.pedal is None else RigPedal(build_pedal(settings.pedal, loaded.bicycle, dt),
                                                         dt)
    handlebar = None
    if settings.handlebar is not None:
        bicycle = loaded.experiment.bicycle
        lateral = loaded.lateral if bicycle is not None and bicycle.lateral is not None else None
        steer_inertia = 0.0 if lateral is None else Eq28Decomposition(lateral).steer_inertia
        handlebar = RigHandlebar(build_handlebar(settings.handlebar, dt, steer_inertia), dt,
                                 renders=lateral is not None, hands=rider_steers)
    return _Rig(pedal, handlebar)


@dataclass(frozen=True)
class _Ridden:
    """The synthetic rider and the vehicle it rides, with the vehicle's footprint [m]."""

    rider: Component
    vehicle: Component
    length: float
    width: float
    rig: tuple[RigPedal | RigHandlebar, ...] = ()
    """The rig's pedal and handlebar units between them, if any."""


Controls = Callable[[RiderWiring, float], Component]
"""What makes a participant's controls for a trial (a rig link, a script) from the wiring
and the master's tick [s]."""


def participant_wiring(loaded: LoadedExperiment) -> RiderWiring:
    """What the experiment's bicycle and platform offer a participant's controls; an
    :class:`InputError` for what they cannot drive yet (a motorcycle, a flywheel that makes
    the speed), so that a real-time session stops before its first trial."""
    experiment = loaded.experiment
    settings = experiment.bicycle
    if settings is None or loaded.bicycle is None:
        raise loaded.document.error("a participant's controls drive a bicycle; this experiment "
                                    "rides a motorcycle, which real-time mode does not drive yet",
                                    ("rider", "model"), value=experiment.rider.model)
    steers = loaded.lateral is not None and settings.lateral is not None
    wiring = RiderWiring(steers=steers, renders_steer=steers, platform=experiment.platform is not None,
                         upright_below=loaded.steering.engage_speed if loaded.steering else 0.0)
    pedal = None if experiment.rig is None else experiment.rig.pedal
    if pedal is None:
        return wiring
    unit = pedal_class(pedal)
    if unit.speed_source:
        usable = " or ".join(name for name, known in PEDAL_UNITS.items() if not known.unit.speed_source)
        raise loaded.document.error(f"a {pedal.unit} rig makes the speed itself, which real-time "
                                    f"mode does not take from the link yet; use a {usable} pedal",
                                    ("rig", "pedal", "unit"), value=pedal.unit)
    params = loaded.bicycle
    # The brake renders the road's resistance at the shaft its limit is stated for.
    return dataclasses.replace(wiring, resistance=LongitudinalModel(params).resistance,
                               newton_metres_per_newton=unit.brake_lever(params))


def _controlled(loaded: LoadedExperiment, controls: Controls) -> _Ridden:
    """A participant's controls (no synthetic rider, no emulated rig units: the rig is real)
    on the experiment's bicycle."""
    wiring = participant_wiring(loaded)
    settings = loaded.experiment.bicycle
    assert settings is not None
    return _Ridden(controls(wiring, loaded.clock.dt), _bicycle(loaded, _Rig(None, None), by_angle=True),
                   settings.length, settings.width)


def _rider_and_vehicle(loaded: LoadedExperiment) -> _Ridden:
    """The experiment's rider on its bicycle or motorcycle (the load checked that they match)."""
    rider = loaded.experiment.rider
    crossings = loaded.scenario.crossings
    motorcycle, schedule = loaded.motorcycle, loaded.lean_schedule
    if isinstance(rider, MotorcycleRiderSettings):
        if motorcycle is None or schedule is None:
            raise BikesimError("a motorcycle rider needs the experiment's motorcycle")
        vehicle = MotorcycleVehicle(motorcycle.longitudinal, motorcycle.lateral, loaded.scenario.path,
                                    loaded.clock.dt, length=motorcycle.length,
                                    large_lean=motorcycle.large_lean)
        # The rider steers in the motorcycle's path frame, whose x axis is the crossing path.
        motorcyclist = CriticalGapMotorcyclist(
            MotorcyclistParams(rider.critical_gap, rider.reaction_time, rider.cruise_speed,
                               rider.steer_noise, rider.decision_noise, rider.start_delay),
            crossings, rider.period, cruise=LaunchCruise(motorcycle.longitudinal),
            steering=PathSteering(schedule, StraightPath(), front_reach=vehicle.front_reach))
        return _Ridden(motorcyclist, vehicle, motorcycle.length, motorcycle.width)
    settings = loaded.experiment.bicycle
    if not isinstance(rider, RiderSettings) or settings is None:
        raise BikesimError("a pedalling rider needs the experiment's bicycle")
    cyclist = CriticalGapRider(
        CriticalGapParams(rider.critical_gap, rider.reaction_time, rider.pedal_torque,
                          rider.max_cadence_rpm, torque_ripple=rider.torque_ripple,
                          decision_noise=rider.decision_noise, start_delay=rider.start_delay),
        crossings, rider.period, steering=loaded.steering, balance_noise=rider.balance_noise)
    rig = _rig(loaded, rider_steers=RIDER_STEER_TORQUE in cyclist.writes)
    return _Ridden(cyclist, _bicycle(loaded, rig), settings.length, settings.width, rig.components)


def _platform(loaded: LoadedExperiment, vehicle: Component) -> PlatformComponent | None:
    """The experiment's motion platform, cueing the vehicle's motion (None without one)."""
    settings = loaded.experiment.platform
    if settings is None:
        return None
    return PlatformComponent(settings.to_config(), leaning=BIKE_LEAN in vehicle.writes,
                             preset=settings.preset)


def _vehicle_overhang(loaded: LoadedExperiment, vehicles: list[PlannedVehicle]) -> float:
    """How far the widest vehicle sticks out of its lane [m] (0 when all fit)."""
    lanes = {crossing.name: crossing.width for crossing in loaded.scenario.crossings}
    return max([0.0, *(0.5 * (v.width - lanes[v.lane]) for v in vehicles)])


NETWORK_ATTACHMENT_LIMIT = 4 * 1024 * 1024
"""bytes; a larger SUMO network is stored once per experiment folder, not in every trial."""


def _trial_metadata(loaded: LoadedExperiment, plan: TrialPlan, participant: str,
                    seed: list[int], network: bytes) -> dict[str, str]:
    """The trial file's ``trial_start`` metadata: what a colleague needs to re-run the trial."""
    experiment = loaded.experiment
    return {
        "experiment": experiment.name,
        "protocol_sha256": loaded.sha256,
        "participant": participant,
        "participant_index": str(loaded.participant_index(participant)),
        "participant_group": experiment.participant(participant).group or "",
        # The vehicle ridden: the protocol's bicycle_by_participant rules may choose one
        # other than the resolved experiment's own bicycle section names.
        **({"vehicle": orjson.dumps(loaded.vehicle_for(participant).describe()).decode()}
           if loaded.participant_vehicles else {}),
        "trial_index": str(plan.index),
        "seed": orjson.dumps(seed).decode(),
        "conditions": orjson.dumps(plan.conditions()).decode(),
        "designs": orjson.dumps([dataclasses.asdict(d) for d in plan.designs]).decode(),
        **plan.metadata(),
        "measures": orjson.dumps(loaded.measures).decode(),
        "scenario": loaded.scenario.name,
        "network_sha256": hashlib.sha256(network).hexdigest(),
        "bikesim_version": bikesim.__version__,
        "sumo_version": sumo_version(),
        "wall_clock_start": datetime.now(UTC).isoformat(),
    }


def _attach_network(writer: TrialWriter, out_file: Path, network: bytes, sha256: str) -> None:
    """Attach the ``.net.xml`` the trial ran on, or, when large, keep one copy named by
    its hash in ``<experiment folder>/networks/`` (the trial's metadata names the hash)."""
    if len(network) <= NETWORK_ATTACHMENT_LIMIT:
        writer.add_attachment("network.net.xml", "application/xml", network, 0)
        return
    shared = out_file.parent.parent / "networks" / f"{sha256}.net.xml"
    if not shared.exists():
        shared.parent.mkdir(parents=True, exist_ok=True)
        temporary = shared.with_suffix(".partial")
        temporary.write_bytes(network)
        os.replace(temporary, shared)


def run_trial(loaded: LoadedExperiment, plan: TrialPlan, participant: str, out_file: Path | None,
              *, pace: float | None = None, pacer: Pacer | None = None,
              controls: Controls | None = None, observers: Sequence[Component] = (),
              live: tuple[str, int] | None = None,
              control: SessionControl | None = None) -> TrialResult:
    """Run one trial into ``out_file``; the file is finished whatever happens.

    ``out_file`` None: no file and no recording at all, only the summary (batch studies
    that keep no trial files). ``pace``: simulated seconds per wall-clock second;
    ``pacer``: real time tick by tick (see :meth:`Master.run`), its timing logged on
    ``/hil/timing`` and summed up in the summary's ``realtime``. ``controls``: a
    participant's controls instead of the synthetic rider (a rig over the device link,
    :meth:`bikesim.hil.connect.RigConnection.rider`, or a script); a link's platform is
    brought home over it after the trial. ``observers``: components that only read the bus
    (the operator's view). ``live``: (host, port) where the trial's channels are published
    as they are written, for Foxglove (:class:`~bikesim.record.mcap.TrialWriter`).
    ``control``: the operator's Go and abort (:class:`SessionControl`).

    Paced by a ``pacer`` and ridden with ``controls``, a protocol's trial holds its traffic
    until its start rule is met (:mod:`bikesim.session.start`); its designed times, its
    timeout and the summary's designed arrivals then count from that moment. Any other run
    starts its traffic with the trial, and a protocol's summary says so (``start.met``:
    ``at once (simulated)``, or ``at once (synthetic rider)`` in real time)."""
    experiment = loaded.experiment
    scenario = loaded.scenario
    clock = loaded.clock
    participant_index = loaded.participant_index(participant)
    seed = trial_seed(loaded, participant_index, plan.index)
    rng = np.random.default_rng(np.random.SeedSequence(seed))
    events = EventLog()
    ctx = TrialContext(clock=clock, bus=SignalBus(), queue=EventQueue(), events=events,
                       phases=PhaseMachine(events, len(scenario.crossings)), rng=rng)
    step_ns = seconds_to_ns(experiment.traffic.step_length)
    vehicles = planned_vehicles(loaded, plan)
    # What a trial file records of the trial: a trial with no file (a batch's) has no use
    # for it, and the resolved experiment's hash costs a YAML dump for each participant.
    network = None if out_file is None else scenario.net_file.read_bytes()
    trial_metadata = ({} if network is None
                      else _trial_metadata(loaded, plan, participant, seed, network))
    with contextlib.ExitStack() as stack:
        writer = None if out_file is None else stack.enter_context(TrialWriter(out_file, live=live))
        if writer is not None and out_file is not None:
            # What a colleague needs to re-run the trial goes first, so that even a file
            # cut short by a crash carries it (see `bikesim recover`).
            writer.add_metadata("trial_start", trial_metadata)
            writer.add_attachment("experiment.resolved.yaml", "application/yaml",
                                  loaded.resolved_yaml.encode(), 0)
            assert network is not None
            _attach_network(writer, out_file, network, trial_metadata["network_sha256"])
            writer.checkpoint()
        traffic_settings = experiment.traffic
        ridden = _rider_and_vehicle(loaded) if controls is None else _controlled(loaded, controls)
        length, width = ridden.length, ridden.width
        ego = None if traffic_settings.ego == "off" else Ego(traffic_settings.ego, length, width)
        witness = (Path(stack.enter_context(tempfile.TemporaryDirectory(prefix="bikesim-loops-")))
                   if traffic_settings.witness else None)
        with SumoSimulation(scenario.net_file, step_ns, seed=int(rng.integers(0, 2**31 - 1)),
                            extra_options=() if witness is None else witness_options(
                                scenario.crossings, witness),
                            report_collisions=witness is not None and ego is not None,
                            ) as simulation:
            # The file keeps the traffic's run-out after the trial: the arrivals the
            # measures take from it are then in the logged positions too.
            start = None if loaded.protocol is None else loaded.protocol.start_settings()
            # The synthetic rider judges the lag at the trial's first step: only a
            # participant's controls (a rig, a script) wait for the rule.
            held = pacer is not None and start is not None and controls is not None
            traffic = GapControlledTraffic(simulation, scenario.crossings, vehicles, ego=ego,
                                           keeps_run_out=writer is not None, held=held)
            timeout_ns = seconds_to_ns(plan.timeout)

            def timeout_after(start_ns: int) -> int:
                tick = clock.first_tick_at_or_after(start_ns + timeout_ns)
                ctx.queue.schedule(tick, lambda tick: ctx.phases.end(
                    "timeout", clock.stamp_ns(tick), f"no crossing within {plan.timeout:g} s"),
                    label="timeout")
                return tick

            def release(sumo_step: int) -> None:
                traffic.release(sumo_step)
                timeout_after(sumo_step * step_ns)

            gate = None
            if held or control is not None:
                gate = TrialStartGate(start if start is not None else StartSettings(),
                                      step_ns / 1e9, release if held else None, control, pacer)
            platform = _platform(loaded, ridden.vehicle)
            logged = [observer for observer in observers if isinstance(observer, LoggedObserver)]
            recorder = None if writer is None else TrialRecorder(
                writer, 1.0 / experiment.output.log_rate_hz, sumo_step_s=step_ns / 1e9,
                bike_signals=ridden.vehicle.writes, rider_signals=ridden.rider.writes,
                scene=SceneSetup(tuple(read_lanes(scenario.net_file).values()), length, width,
                                 round(experiment.output.log_rate_hz
                                       / experiment.output.scene_rate_hz),
                                 platform=platform is not None),
                extra_channels=(*(unit.bus_channel() for unit in ridden.rig),
                                *(() if platform is None else platform.bus_channels()),
                                *(() if pacer is None else (timing_channel(pacer),)),
                                *(observer.bus_channel() for observer in logged)))
            if writer is not None:
                for observer in logged:
                    observer.attach_file(writer)
            components = [
                ridden.rider,
                *ridden.rig,
                ridden.vehicle,
                *(() if platform is None else (platform,)),
                *(() if gate is None else (gate,)),  # before the traffic it releases
                traffic,
                CrossingDetector(scenario.crossings, length, width, clock.dt,
                                 vehicle_overhang=_vehicle_overhang(loaded, vehicles),
                                 end_on_collision=traffic_settings.on_collision == "end_trial"),
                *observers,
                *(() if recorder is None else (recorder,)),
            ]
            master = Master(ctx, components)
            if held:
                # The timeout is scheduled at the release; the wait itself is bounded.
                last_tick = clock.first_tick_at_or_after(
                    seconds_to_ns(START_WAIT_LIMIT) + step_ns + timeout_ns)
            else:
                last_tick = timeout_after(0)
            result = master.run(max_ticks=last_tick + 1, pace=pace, pacer=pacer)
            if isinstance(ridden.rider, LinkRider):
                ridden.rider.home(None if platform is None else platform.home_positions,
                                  0.0 if platform is None else platform.period_s)
        if witness is not None and result.error is None:
            # SUMO has closed and written its loops' output: their passages go to the
            # file beside bikesim's arrivals and passes.
            for passage in read_witness(witness):
                if passage.vehicle == EGO_ID:
                    continue  # the bicycle itself, placed on the loop as it crossed the lane
                event = events.record("loop_passage", seconds_to_ns(passage.enter),
                                      lane=passage.lane, vehicle=passage.vehicle,
                                      enter=passage.enter, leave=passage.leave)
                if writer is not None and recorder is not None:
                    writer.write(recorder.events_channel, event.stamp_ns, event.as_message())
        phases = ctx.phases
        end_ns = phases.end_stamp_ns if phases.end_stamp_ns is not None else clock.stamp_ns(
            result.end_tick)
        designs = plan.designs
        if traffic.released_step is not None:
            # The stream ran from its release: its designed arrivals on the file's clock.
            offset = traffic.released_step * step_ns / 1e9
            designs = tuple(dataclasses.replace(design, lag=design.lag + offset)
                            for design in designs)
        summary = compute_measures([event.as_message() for event in events.events],
                                   designs, phases.outcome or "aborted", phases.reason,
                                   end_ns / 1e9)
        summary.update({c.name: measures for c in components if (measures := c.measures())})
        if start is not None and not held:
            summary["start"] = start_at_once(start.rule, SIMULATED_START if pacer is None
                                             else SYNTHETIC_START)
        elif start is None:
            summary.pop("start", None)  # listed trials have no start rule
        if pacer is not None:
            timing = pacer.summary()
            summary["realtime"] = {**dataclasses.asdict(timing), "overrun_share": timing.overrun_share,
                                   "priority": pacer.priority}
        if writer is not None and recorder is not None:
            writer.write(recorder.summary_channel, end_ns, summary)
            writer.add_metadata("trial", {**trial_metadata, "outcome": summary["outcome"],
                                          "reason": summary["reason"]})
    return TrialResult(plan, out_file, summary, result.error, traffic.steps_taken,
                       result.end_tick)


def warm_up(loaded: LoadedExperiment, plan: TrialPlan, participant: str) -> None:
    """Run ``plan`` once as fast as possible, with no file, before anything is paced.

    The compiled kernels load from their cache at their first call; in a paced trial that
    first call (the rider pushing off, the bicycle entering the lane) would stall a tick
    by a tenth of a second."""
    run_trial(loaded, plan, participant, None)
