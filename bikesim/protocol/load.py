"""Loading an experiment: parse, validate, resolve the scenario, plan the trials.

Everything that can be wrong with the input is found here, before anything
runs or any output folder is created. The stream planning itself is in
:mod:`bikesim.protocol.planning`.
"""

from __future__ import annotations

import hashlib
from collections.abc import Mapping
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

from bikesim.errors import InputError
from bikesim.protocol.experiment import (
    MOTORCYCLE_LENGTH,
    MOTORCYCLE_RIDER,
    Experiment,
    MotorcycleSettings,
)
from bikesim.protocol.planning import TrialPlan, plan_trials
from bikesim.protocol.validation import validate_document
from bikesim.protocol.yamlio import YamlDocument, dump_yaml, load_yaml
from bikesim.riders.motorcycle_controls import DEFAULT_DESIGN_SPEEDS, LeanSchedule
from bikesim.riders.steering import SteeringSchedule, design_schedule
from bikesim.sim.clock import Clock, seconds_to_ns
from bikesim.traffic.network import read_lanes
from bikesim.traffic.scenario import Scenario, load_scenario
from bikesim.vehicles.longitudinal import PRESETS, LongitudinalParams
from bikesim.vehicles.motorcycle import (
    LATERAL_PRESETS,
    LONGITUDINAL_PRESETS,
    EngineMap,
    MotorcycleLongitudinalParams,
    SharpParams,
    design_lean_rider,
)
from bikesim.vehicles.motorcycle_vehicle import footprint_length
from bikesim.vehicles.whipple import PRESETS as WHIPPLE_PRESETS
from bikesim.vehicles.whipple import WhippleParams

__all__ = ["LoadedExperiment", "MotorcycleSetup", "TrialPlan", "find_upwards", "load_experiment"]


@dataclass(frozen=True)
class MotorcycleSetup:
    """An experiment's motorcycle, resolved: the parameters of Arioui et al.'s (2010,
    doi:10.1109/TMECH.2009.2035499) eq. 36 and of Sharp's (1971) lateral model (eq. 37),
    the footprint's length and width [m], and whether gravity acts through ``tan φ``."""

    longitudinal: MotorcycleLongitudinalParams
    lateral: SharpParams
    length: float
    width: float
    large_lean: bool


@dataclass(frozen=True)
class LoadedExperiment:
    """A validated experiment with its built scenario and trial plans.

    Exactly one of ``bicycle`` (its longitudinal parameters, with ``lateral`` when it
    leans) and ``motorcycle`` is set."""

    path: Path
    document: YamlDocument
    experiment: Experiment
    scenario: Scenario
    bicycle: LongitudinalParams | None
    lateral: WhippleParams | None
    clock: Clock
    trials: tuple[TrialPlan, ...]
    """The first participant's trial plans (every participant's, unless a stream draws gaps)."""
    participant_trials: tuple[tuple[TrialPlan, ...], ...] = ()
    """Every participant's trial plans, in the order of ``experiment.participants``."""
    motorcycle: MotorcycleSetup | None = None

    @cached_property
    def resolved_yaml(self) -> str:
        """The experiment with every default filled in, as YAML."""
        resolved = self.experiment.model_dump(mode="json")
        # The vehicle section the file does not use is left out rather than written as
        # null: a bicycle experiment resolves (and hashes) as before motorcycles existed.
        for vehicle in ("bicycle", "motorcycle"):
            if resolved[vehicle] is None:
                del resolved[vehicle]
        return dump_yaml(resolved)

    @cached_property
    def steering(self) -> SteeringSchedule | None:
        """The synthetic rider's balance controller, designed once per experiment."""
        if self.lateral is None:
            return None
        return design_schedule(self.lateral, self.experiment.rider.period)

    @cached_property
    def lean_schedule(self) -> LeanSchedule | None:
        """The synthetic motorcyclist's eq. 41 lean steering (Arioui et al. 2010), designed
        once per experiment at :data:`DEFAULT_DESIGN_SPEEDS` (seconds of work)."""
        motorcycle = self.motorcycle
        if motorcycle is None:
            return None
        return LeanSchedule(motorcycle.lateral, tuple(
            design_lean_rider(motorcycle.lateral, speed, large_lean=motorcycle.large_lean)
            for speed in DEFAULT_DESIGN_SPEEDS))

    @cached_property
    def sha256(self) -> str:
        """Hash of the resolved experiment: equal hashes mean the same study."""
        return hashlib.sha256(self.resolved_yaml.encode()).hexdigest()

    def trials_for(self, participant: str) -> tuple[TrialPlan, ...]:
        """The trial plans of ``participant``, whose seed draws its background gaps."""
        index = self.participant_index(participant)
        return self.participant_trials[index] if self.participant_trials else self.trials

    def participant_index(self, participant: str) -> int:
        try:
            return self.experiment.participants.index(participant)
        except ValueError:
            raise InputError(f"unknown participant; the experiment lists "
                             f"{', '.join(self.experiment.participants)}", file=self.path,
                             line=self.document.line_of(("participants",)),
                             field="participants", value=participant, has_value=True) from None


def find_upwards(start: Path, relative: str) -> Path | None:
    """``relative`` resolved against ``start`` or its nearest parent folder that has it."""
    candidate = Path(relative)
    if candidate.is_absolute():
        return candidate if candidate.exists() else None
    for folder in (start, *start.parents):
        if (folder / candidate).exists():
            return folder / candidate
    return None


def load_experiment(path: Path) -> LoadedExperiment:
    """Parse, validate and plan ``path``; raises :class:`InputError` on the first problem."""
    document = load_yaml(path)
    experiment = validate_document(document, Experiment)
    clock = _check_timing(document, experiment)
    folder = find_upwards(path.resolve().parent, experiment.traffic.scenario)
    if folder is None or not folder.is_dir():
        raise document.error("no such scenario folder here or in any parent folder",
                             ("traffic", "scenario"), value=experiment.traffic.scenario)
    scenario = load_scenario(folder)
    _check_vehicle(document, experiment)
    bicycle = lateral = motorcycle = None
    if experiment.bicycle is not None:
        bicycle = PRESETS[experiment.bicycle.preset].with_overrides(**experiment.bicycle.overrides())
        lateral = _lateral_params(document, experiment)
    if experiment.motorcycle is not None:
        motorcycle = _motorcycle(document, experiment.motorcycle)
        # The footprint left out is the geometry's: write it in, so that the resolved
        # experiment (in every trial file) names the length the trial used.
        experiment = experiment.model_copy(update={"motorcycle": experiment.motorcycle.model_copy(
            update={"length": motorcycle.length})})
    network = read_lanes(scenario.net_file)
    limits = {crossing.name: network[crossing.sumo_lane].speed for crossing in scenario.crossings}
    plans = plan_trials(document, experiment, scenario, limits)
    return LoadedExperiment(path, document, experiment, scenario, bicycle, lateral, clock, plans[0],
                            plans, motorcycle)


def _check_vehicle(document: YamlDocument, experiment: Experiment) -> None:
    """Exactly one vehicle section, and the one the rider rides."""
    bicycle, motorcycle, rider = experiment.bicycle, experiment.motorcycle, experiment.rider.model
    if bicycle is not None and motorcycle is not None:
        raise document.error("give either a bicycle or a motorcycle section, not both",
                             ("motorcycle",), has_value=False)
    if rider == MOTORCYCLE_RIDER and motorcycle is None:
        raise document.error("this rider rides a motorcycle: the experiment needs a motorcycle "
                             "section (and no bicycle section)", ("rider", "model"), value=rider)
    if rider != MOTORCYCLE_RIDER and bicycle is None:
        where = ("motorcycle",) if motorcycle is not None else ("bicycle",)
        raise document.error(f"the rider model {rider} pedals a bicycle; a motorcycle needs "
                             f"rider.model {MOTORCYCLE_RIDER} (with cruise_speed), a bicycle a "
                             "bicycle section", where, has_value=False)


def _motorcycle(document: YamlDocument, settings: MotorcycleSettings) -> MotorcycleSetup:
    """The motorcycle's parameters: presets with the file's overrides, checked here."""
    loc = ("motorcycle", "longitudinal_overrides")
    overrides = settings.longitudinal_overrides
    longitudinal_values: dict[str, Any] = {}
    for name, value in overrides.items():
        if name == "engine_map":
            longitudinal_values[name] = _engine_map(document, (*loc, name), value)
        elif name == "gear_ratios" and isinstance(value, list):
            longitudinal_values[name] = tuple(value)
        else:
            longitudinal_values[name] = value
    try:
        longitudinal = LONGITUDINAL_PRESETS[settings.longitudinal_preset].with_overrides(
            **longitudinal_values)
    except InputError as exc:
        field = exc.field or ""
        raise document.error(exc.problem, (*loc, field), value=overrides.get(field),
                             has_value=field in overrides) from None
    try:
        lateral = LATERAL_PRESETS[settings.lateral_preset].with_overrides(**settings.lateral_overrides)
    except InputError as exc:
        field = exc.field or ""
        raise document.error(exc.problem, ("motorcycle", "lateral_overrides", field),
                             value=settings.lateral_overrides.get(field),
                             has_value=field in settings.lateral_overrides) from None
    length = footprint_length(lateral) if settings.length is None else settings.length
    low, high = MOTORCYCLE_LENGTH
    if settings.length is None and not low < length <= high:
        raise document.error(f"the lateral geometry gives a footprint of {length:.3f} m "
                             f"(R_r + wheelbase + R_f), outside ({low:g}, {high:g}] m: give the "
                             "length", ("motorcycle", "lateral_overrides"),
                             value=settings.lateral_overrides)
    # MotorcycleVehicle places the front length − R_r ahead of the rear contact and steers
    # by the point A, b ahead of it: the front must lie ahead of A.
    if not length > lateral.Rr + lateral.b:
        raise document.error(f"must put the front ahead of the rear frame's centre of mass: "
                             f"> R_r + b = {lateral.Rr + lateral.b:.3f} m",
                             ("motorcycle", "length"), value=length)
    return MotorcycleSetup(longitudinal, lateral, length, settings.width, settings.large_lean)


def _engine_map(document: YamlDocument, loc: tuple[str, ...], value: Any) -> EngineMap:
    """An ``engine_map`` override: ``{speeds_rpm, throttles, torque}`` (rev/min, 0..1, N·m)."""
    keys = ("speeds_rpm", "throttles", "torque")
    if not isinstance(value, Mapping) or set(value) != set(keys):
        raise document.error(f"must be a mapping of exactly {', '.join(keys)}", loc, value=value)

    def numbers(name: str, items: Any) -> tuple[float, ...]:
        if not isinstance(items, list) or not all(
                isinstance(v, int | float) and not isinstance(v, bool) for v in items):
            raise document.error("must be a list of numbers", (*loc, name), value=items)
        return tuple(float(v) for v in items)

    torque = value["torque"]
    if not isinstance(torque, list):
        raise document.error("must be a list of rows, one per throttle", (*loc, "torque"), value=torque)
    try:
        return EngineMap(numbers("speeds_rpm", value["speeds_rpm"]),
                         numbers("throttles", value["throttles"]),
                         tuple(numbers("torque", row) for row in torque))
    except InputError as exc:
        field = exc.field or ""
        raise document.error(exc.problem, (*loc, field), value=exc.value,
                             has_value=exc.has_value) from None


def _lateral_params(document: YamlDocument, experiment: Experiment) -> WhippleParams | None:
    settings = None if experiment.bicycle is None else experiment.bicycle.lateral
    if settings is None:
        return None
    if settings.steer_input == "angle":
        # Only a rig's handlebar measures a steer angle; the synthetic rider steers by torque.
        raise document.error("steering by angle needs a rig that measures the handlebar, and "
                             "experiments have no rig yet; use torque",
                             ("bicycle", "lateral", "steer_input"), value="angle")
    try:
        return WHIPPLE_PRESETS[settings.preset].with_overrides(**settings.overrides)
    except InputError as exc:
        field = exc.field or ""
        raise document.error(exc.problem, ("bicycle", "lateral", "overrides", field),
                             value=settings.overrides.get(field)) from None


def _check_timing(document: YamlDocument, experiment: Experiment) -> Clock:
    dt_ns = seconds_to_ns(experiment.timestep)
    if dt_ns <= 0 or seconds_to_ns(experiment.timestep) % 1000:
        raise document.error("must be a whole number of microseconds", ("timestep",),
                             value=experiment.timestep)
    clock = Clock(dt_ns)
    step_ns = seconds_to_ns(experiment.traffic.step_length)
    if step_ns % dt_ns or step_ns % 1_000_000:
        raise document.error(f"must be a whole number of milliseconds and an integer multiple "
                             f"of the timestep {experiment.timestep:g} s",
                             ("traffic", "step_length"), value=experiment.traffic.step_length)
    rider_ns = seconds_to_ns(experiment.rider.period)
    if rider_ns % dt_ns or rider_ns > step_ns:
        # A rider slower than the traffic would miss the vehicles passing between its looks.
        raise document.error(f"must be an integer multiple of the timestep {experiment.timestep:g} s "
                             f"and at most SUMO's step {experiment.traffic.step_length:g} s",
                             ("rider", "period"), value=experiment.rider.period)
    log_period_ns = 1e9 / experiment.output.log_rate_hz
    if abs(log_period_ns / dt_ns - round(log_period_ns / dt_ns)) > 1e-9:
        raise document.error(f"the logging period must be an integer multiple of the timestep "
                             f"{experiment.timestep:g} s", ("output", "log_rate_hz"),
                             value=experiment.output.log_rate_hz)
    samples_per_scene = experiment.output.log_rate_hz / experiment.output.scene_rate_hz
    if samples_per_scene < 1 - 1e-9 or abs(samples_per_scene - round(samples_per_scene)) > 1e-9:
        raise document.error(f"the logging rate {experiment.output.log_rate_hz:g} Hz must be an "
                             f"integer multiple of it", ("output", "scene_rate_hz"),
                             value=experiment.output.scene_rate_hz)
    return clock


