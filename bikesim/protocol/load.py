"""Loading an experiment: parse, validate, resolve the scenario, plan the trials.

Everything that can be wrong with the input is found here, before anything
runs or any output folder is created. The stream planning itself is in
:mod:`bikesim.protocol.planning`.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

from bikesim.errors import InputError
from bikesim.protocol.experiment import Experiment
from bikesim.protocol.planning import TrialPlan, plan_trials
from bikesim.protocol.validation import validate_document
from bikesim.protocol.yamlio import YamlDocument, dump_yaml, load_yaml
from bikesim.riders.steering import SteeringSchedule, design_schedule
from bikesim.sim.clock import Clock, seconds_to_ns
from bikesim.traffic.network import read_lanes
from bikesim.traffic.scenario import Scenario, load_scenario
from bikesim.vehicles.longitudinal import PRESETS, LongitudinalParams
from bikesim.vehicles.whipple import PRESETS as WHIPPLE_PRESETS
from bikesim.vehicles.whipple import WhippleParams

__all__ = ["LoadedExperiment", "TrialPlan", "find_upwards", "load_experiment"]



@dataclass(frozen=True)
class LoadedExperiment:
    """A validated experiment with its built scenario and trial plans."""

    path: Path
    document: YamlDocument
    experiment: Experiment
    scenario: Scenario
    bicycle: LongitudinalParams
    lateral: WhippleParams | None
    clock: Clock
    trials: tuple[TrialPlan, ...]
    """The first participant's trial plans (every participant's, unless a stream draws gaps)."""
    participant_trials: tuple[tuple[TrialPlan, ...], ...] = ()
    """Every participant's trial plans, in the order of ``experiment.participants``."""

    @cached_property
    def resolved_yaml(self) -> str:
        """The experiment with every default filled in, as YAML."""
        return dump_yaml(self.experiment.model_dump(mode="json"))

    @cached_property
    def steering(self) -> SteeringSchedule | None:
        """The synthetic rider's balance controller, designed once per experiment."""
        if self.lateral is None:
            return None
        return design_schedule(self.lateral, self.experiment.rider.period)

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
    bicycle = PRESETS[experiment.bicycle.preset].with_overrides(**experiment.bicycle.overrides())
    lateral = _lateral_params(document, experiment)
    network = read_lanes(scenario.net_file)
    limits = {crossing.name: network[crossing.sumo_lane].speed for crossing in scenario.crossings}
    plans = plan_trials(document, experiment, scenario, limits)
    return LoadedExperiment(path, document, experiment, scenario, bicycle, lateral, clock, plans[0],
                            plans)


def _lateral_params(document: YamlDocument, experiment: Experiment) -> WhippleParams | None:
    settings = experiment.bicycle.lateral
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
    return clock


