"""Loading an experiment: parse, validate, resolve the scenario, plan the trials.

Everything that can be wrong with the input is found here, before anything
runs or any output folder is created. The stream planning itself is in
:mod:`bikesim.protocol.planning`.
"""

from __future__ import annotations

import dataclasses
import hashlib
from collections.abc import Mapping
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any, Literal

import orjson
from pydantic import ValidationError

from bikesim.errors import InputError
from bikesim.foundation.limits import STEP_LENGTH_RESOLUTION_NS
from bikesim.foundation.network import read_lanes
from bikesim.foundation.validation import validate_document
from bikesim.foundation.yamlio import YamlDocument, dump_yaml, find_upwards, load_yaml
from bikesim.protocol.experiment import (
    MOTORCYCLE_LENGTH,
    MOTORCYCLE_RIDER,
    Experiment,
    MotorcycleRiderSettings,
    MotorcycleSettings,
    RiderSettings,
)
from bikesim.protocol.planning import TrialPlan, plan_trials
from bikesim.protocol.protocol import (
    DEFAULT_MEASURES,
    BicycleRule,
    MeasureName,
    ParticipantId,
    ParticipantRecord,
    ProtocolSettings,
)
from bikesim.protocol.schedule import ProtocolSource, plan_protocol
from bikesim.protocol.sites import Site
from bikesim.riders.motorcycle_controls import DEFAULT_DESIGN_SPEEDS, LeanSchedule
from bikesim.riders.population import (
    MAX_PARTICIPANTS,
    SyntheticPerson,
    check_rider_fields,
    participant_ids,
    sample_population,
)
from bikesim.riders.steering import SteeringSchedule, design_schedule
from bikesim.sim.clock import Clock, seconds_to_ns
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

__all__ = ["LoadedExperiment", "MotorcycleSetup", "ParticipantVehicle", "TrialPlan", "find_upwards",
           "load_experiment"]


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
class ParticipantVehicle:
    """The vehicle one participant rides, resolved from the experiment, the protocol's
    ``bicycle_by_participant`` rules and the participant's record.

    preset: the longitudinal preset (``Hank24in``, ``YamahaRD125``); rule: the rule of
    ``bicycle_by_participant`` that chose it (from 0), None without rules; lateral_preset:
    the leaning bicycle's Whipple preset (None when it does not lean, and for a
    motorcycle); rider_mass [kg] and where it comes from: ``participant`` (the record's
    mass, which overrides the vehicle section's), ``experiment`` (``bicycle.rider_mass``
    or the motorcycle's ``rider_mass`` override) or ``preset``. Exactly one of
    ``bicycle`` (with ``lateral`` when it leans) and ``motorcycle`` is set.
    """

    preset: str
    rule: int | None
    lateral_preset: str | None
    rider_mass: float
    rider_mass_from: Literal["participant", "experiment", "preset"]
    bicycle: LongitudinalParams | None
    lateral: WhippleParams | None
    motorcycle: MotorcycleSetup | None

    def describe(self) -> dict[str, Any]:
        """What plans print and plan hashes cover."""
        return {"preset": self.preset, "rule": self.rule, "lateral_preset": self.lateral_preset,
                "rider_mass": self.rider_mass, "rider_mass_from": self.rider_mass_from}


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
    """The first participant's trial plans (every participant's too, unless a stream draws gaps
    or a protocol orders trials by participant: use :meth:`trials_for`)."""
    participant_trials: tuple[tuple[TrialPlan, ...], ...] = ()
    """Every participant's trial plans, in the order of ``experiment.participants``."""
    motorcycle: MotorcycleSetup | None = None
    participant_vehicles: tuple[ParticipantVehicle, ...] = ()
    """Every participant's vehicle, in the order of ``experiment.participants``; ``bicycle``,
    ``lateral`` and ``motorcycle`` above are the experiment's own, before any participant's
    rule or mass (:meth:`for_participant` puts a participant's in their place)."""
    protocol: ProtocolSettings | None = None
    """The protocol as resolved (also ``experiment.protocol``), None for listed ``trials``."""
    protocol_path: Path | None = None
    """The protocol's own file, None when inline or for listed trials."""
    people: tuple[SyntheticPerson, ...] = ()
    """A batch's synthetic participants as drawn from the population, in the order of
    ``experiment.participants`` (empty unless loaded with ``population_size``)."""
    participant_riders: tuple[RiderSettings | MotorcycleRiderSettings, ...] = ()
    """Each synthetic participant's rider section: the experiment's with the group's
    parameters drawn in (:meth:`for_participant` puts it in place)."""

    @property
    def measures(self) -> tuple[MeasureName, ...]:
        """What the study reports: the protocol's ``measures``, the default ones for listed
        trials (what ``run`` and ``review`` print)."""
        return DEFAULT_MEASURES if self.protocol is None else tuple(self.protocol.measures)

    @cached_property
    def resolved_yaml(self) -> str:
        """The experiment with every default filled in, as YAML."""
        resolved = self.experiment.model_dump(mode="json")
        # The vehicle section the file does not use is left out rather than written as
        # null: a bicycle experiment resolves (and hashes) as before motorcycles existed.
        for vehicle in ("bicycle", "motorcycle"):
            if resolved[vehicle] is None:
                del resolved[vehicle]
        # Likewise whichever of trials and protocol the file does not use, and a lab
        # section it does not have (an experiment without one resolves, and hashes, alike).
        for unused in ("trials", "protocol", "lab"):
            if resolved[unused] is None:
                del resolved[unused]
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
        """The trial plans of ``participant``: its order of blocks and conditions, and the
        background gaps its seed draws."""
        index = self.participant_index(participant)
        return self.participant_trials[index] if self.participant_trials else self.trials

    def vehicle_for(self, participant: str) -> ParticipantVehicle:
        """The vehicle ``participant`` rides (its bicycle by the protocol's rules, its mass)."""
        return self.participant_vehicles[self.participant_index(participant)]

    def for_participant(self, participant: str) -> LoadedExperiment:
        """This experiment with ``participant``'s vehicle as ``bicycle``, ``lateral`` and
        ``motorcycle``, which the trial runner uses: run a participant's trials with it."""
        vehicle = self.vehicle_for(participant)
        experiment = self.experiment
        if self.participant_riders:
            # The trial file's resolved experiment then names the rider as drawn.
            rider = self.participant_riders[self.participant_index(participant)]
            experiment = experiment.model_copy(update={"rider": rider})
        mine = dataclasses.replace(self, experiment=experiment, bicycle=vehicle.bicycle,
                                   lateral=vehicle.lateral, motorcycle=vehicle.motorcycle)
        # The riders' controllers cost seconds to design and depend on the lateral models
        # only, which a participant's mass does not change.
        if mine.lateral == self.lateral and "steering" in self.__dict__:
            mine.__dict__["steering"] = self.__dict__["steering"]
        if (mine.motorcycle is not None and self.motorcycle is not None
                and mine.motorcycle.lateral == self.motorcycle.lateral
                and mine.motorcycle.large_lean == self.motorcycle.large_lean
                and "lean_schedule" in self.__dict__):
            mine.__dict__["lean_schedule"] = self.__dict__["lean_schedule"]
        return mine

    def plan_identity(self, participant: str) -> dict[str, Any]:
        """Everything ``participant``'s trials depend on, as plain data: the resolved
        experiment without its list of participants, the participant's index and record,
        its vehicle (:meth:`ParticipantVehicle.describe`) and every trial's
        :meth:`TrialPlan.record` in order. Adding participants at the end, or changing
        another participant's record, leaves it unchanged."""
        index = self.participant_index(participant)
        experiment = self.experiment.model_dump(mode="json")
        del experiment["participants"]
        for unused in ("bicycle", "motorcycle", "trials", "protocol", "lab"):
            if experiment[unused] is None:
                del experiment[unused]
        record = self.experiment.participant(participant).model_dump(mode="json", exclude_none=True)
        return {"experiment": experiment, "participant": {"index": index, **record},
                "vehicle": self.participant_vehicles[index].describe(),
                "trials": [plan.record() for plan in self.trials_for(participant)]}

    def plan_sha256(self, participant: str) -> str:
        """sha256 of the canonical JSON (keys sorted, no spaces) of :meth:`plan_identity`:
        equal for two loads exactly when the participant's trials would be the same."""
        text = orjson.dumps(self.plan_identity(participant), option=orjson.OPT_SORT_KEYS)
        return hashlib.sha256(text).hexdigest()

    def participant_index(self, participant: str) -> int:
        try:
            return self.experiment.participants.index(participant)
        except ValueError:
            raise InputError(f"unknown participant; the experiment lists "
                             f"{', '.join(self.experiment.participants)}", file=self.path,
                             line=self.document.line_of(("participants",)),
                             field="participants", value=participant, has_value=True) from None


def load_experiment(path: Path, *, population_size: int | None = None) -> LoadedExperiment:
    """Parse, validate and plan ``path``; raises :class:`InputError` on the first problem.

    ``population_size``: instead of the listed participants, the first that many
    participants of the experiment's ``population`` (a batch study), each with the rider
    its group draws."""
    document = load_yaml(path)
    experiment = validate_document(document, Experiment)
    people: tuple[SyntheticPerson, ...] = ()
    riders: tuple[RiderSettings | MotorcycleRiderSettings, ...] = ()
    if population_size is not None:
        experiment, people, riders = _synthetic_participants(document, experiment, population_size)
    source = _protocol_source(document, experiment, path)
    if source is not None:
        experiment = _apply_end_rules(document, experiment, source)
        if people:
            _check_rule_groups(experiment, source)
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
    if experiment.rig is not None:
        _check_rig(document, experiment, bicycle, clock.dt)
    if experiment.motorcycle is not None:
        motorcycle = _motorcycle(document, experiment.motorcycle)
        # The footprint left out is the geometry's: write it in, so that the resolved
        # experiment (in every trial file) names the length the trial used.
        experiment = experiment.model_copy(update={"motorcycle": experiment.motorcycle.model_copy(
            update={"length": motorcycle.length})})
    network = read_lanes(scenario.net_file)
    limits = {crossing.name: network[crossing.sumo_lane].speed for crossing in scenario.crossings}
    vehicles = _participant_vehicles(document, experiment, source, bicycle, lateral, motorcycle)
    protocol = None
    if source is None:
        plans = plan_trials(document, experiment, scenario, limits)
    else:
        planned = plan_protocol(source, experiment, scenario, limits)
        plans, protocol = planned.participants, planned.resolved
        # The resolved experiment holds the protocol itself (with its CSV rows), so that its
        # hash and every trial file's copy say what was run.
        experiment = experiment.model_copy(update={"protocol": protocol})
    protocol_path = source.site.document.path if source is not None and not source.site.prefix else None
    return LoadedExperiment(path, document, experiment, scenario, bicycle, lateral, clock, plans[0],
                            plans, motorcycle, vehicles, protocol, protocol_path, people, riders)


def _check_rule_groups(experiment: Experiment, source: ProtocolSource) -> None:
    """Refuse a ``bicycle_by_participant`` rule whose group the population does not declare:
    it would silently match nobody."""
    groups = [] if experiment.population is None else [g.name for g in experiment.population.groups]
    for number, rule in enumerate(source.settings.bicycle_by_participant):
        if rule.group is not None and rule.group not in groups:
            raise source.site.at("bicycle_by_participant").error(
                f"unknown group; the experiment's population declares {', '.join(groups)}",
                (number, "group"), value=rule.group)


def _synthetic_participants(document: YamlDocument, experiment: Experiment, size: int
                            ) -> tuple[Experiment, tuple[SyntheticPerson, ...],
                                       tuple[RiderSettings | MotorcycleRiderSettings, ...]]:
    """The experiment with the population's first ``size`` participants in place of the
    listed ones, the people as drawn and each one's rider section."""
    population = experiment.population
    if population is None:
        raise document.error("declares no population, which a batch study draws its synthetic "
                             "participants from; add population: {groups: [...]}", ("population",),
                             has_value=False)
    if not 1 <= size <= MAX_PARTICIPANTS:
        raise InputError(f"must be from 1 to {MAX_PARTICIPANTS}", field="--participants", value=size,
                         has_value=True)
    declared = population.size
    if declared is not None and size > declared:
        raise InputError(f"is more than the {declared} participants the population's group counts "
                         "declare", field="--participants", value=size, has_value=True)
    rider = experiment.rider
    unknown = check_rider_fields(population, tuple(type(rider).model_fields))
    if unknown is not None:
        number, name = unknown
        kind = "motorcyclist" if isinstance(rider, MotorcycleRiderSettings) else "bicycle's rider"
        raise document.error(f"the {kind} has no parameter {name}", ("population", "groups", number, name),
                             value=getattr(population.groups[number], name))
    numbers = {group.name: number for number, group in enumerate(population.groups)}
    people = sample_population(population, experiment.seed, size)
    records, riders = [], []
    for person, pid in zip(people, participant_ids(size), strict=True):
        loc: tuple[int | str, ...] = ("population", "groups", numbers[person.group])
        try:
            records.append(ParticipantId(ParticipantRecord(id=pid, group=person.group, **person.person)))
            riders.append(type(rider).model_validate({**rider.model_dump(), **person.rider}))
        except ValidationError as exc:
            problem = exc.errors()[0]
            field = str(problem["loc"][0]) if problem["loc"] else ""
            drawn = person.parameters.get(field)
            where = (*loc, field) if field in person.parameters else loc
            raise document.error(f"participant {pid}'s draw of {field or 'its parameters'} is not "
                                 f"allowed: {problem['msg']}; bound the distribution (low/high)",
                                 where, value=drawn, has_value=drawn is not None) from None
    return (experiment.model_copy(update={"participants": records}), tuple(people), tuple(riders))


def _protocol_source(document: YamlDocument, experiment: Experiment, path: Path) -> ProtocolSource | None:
    """The experiment's protocol and where it stands, or None for listed ``trials``."""
    if experiment.trials is not None and experiment.protocol is not None:
        raise document.error("give either trials or protocol, not both: listed trials are a "
                             "protocol of one fixed block", ("protocol",), has_value=False)
    if experiment.protocol is None:
        if experiment.trials is None:
            raise document.error("required field is missing: give trials (the trials, listed) or "
                                 "protocol (a protocol file, or the protocol itself)", ("trials",),
                                 has_value=False)
        return None
    folder = path.resolve().parent
    if isinstance(experiment.protocol, ProtocolSettings):
        return ProtocolSource(experiment.protocol, Site(document, ("protocol",)), folder)
    found = find_upwards(folder, experiment.protocol)
    if found is None or not found.is_file():
        what = "is a folder, not a protocol file" if found is not None else \
            "no such protocol file here or in any parent folder"
        raise document.error(what, ("protocol",), value=experiment.protocol)
    protocol_document = load_yaml(found)
    settings = validate_document(protocol_document, ProtocolSettings)
    return ProtocolSource(settings, Site(protocol_document), found.parent)


def _apply_end_rules(document: YamlDocument, experiment: Experiment, source: ProtocolSource) -> Experiment:
    """The protocol's collision rule as the experiment's ``traffic.on_collision``."""
    rule = source.settings.end.on_collision
    if rule is None:
        return experiment
    traffic = experiment.traffic
    if "on_collision" in traffic.model_fields_set and traffic.on_collision != rule:
        raise document.error(f"the protocol's end.on_collision is {rule}: leave this out, or make "
                             f"them agree", ("traffic", "on_collision"), value=traffic.on_collision)
    return experiment.model_copy(update={"traffic": traffic.model_copy(update={"on_collision": rule})})


def _participant_vehicles(document: YamlDocument, experiment: Experiment, source: ProtocolSource | None,
                          bicycle: LongitudinalParams | None, lateral: WhippleParams | None,
                          motorcycle: MotorcycleSetup | None) -> tuple[ParticipantVehicle, ...]:
    """Each participant's vehicle: the bicycle its rule chooses, its mass as the rider's."""
    rules = [] if source is None else source.settings.bicycle_by_participant
    site = None if source is None else source.site.at("bicycle_by_participant")
    if rules and site is not None:
        if experiment.bicycle is None:
            raise site.error("chooses a bicycle, but this experiment rides a motorcycle; leave the "
                             "rules out of its protocol", (), has_value=False)
        if "preset" in experiment.bicycle.model_fields_set:
            raise document.error("chosen for each participant by the protocol's "
                                 "bicycle_by_participant; leave it out here", ("bicycle", "preset"),
                                 value=experiment.bicycle.preset)
        for number, bounds in enumerate(rules):
            for low, high in (("min_age", "max_age"), ("min_height", "max_height")):
                bottom, top = getattr(bounds, low), getattr(bounds, high)
                if bottom is not None and top is not None and bottom > top:
                    raise site.error(f"must be at least {low} ({bottom:g}); no one would match",
                                     (number, high), value=top)
    vehicles = []
    for index, entry in enumerate(experiment.participants):
        record = experiment.participant(entry)
        if experiment.motorcycle is not None and motorcycle is not None:
            vehicles.append(_motorcycle_for(document, experiment, index, record, motorcycle))
            continue
        settings = experiment.bicycle
        if settings is None or bicycle is None:
            raise document.error("the experiment needs a bicycle or a motorcycle section", ("bicycle",),
                                 has_value=False)
        rule_number, rule = _matching_rule(document, rules, site, index, record)
        preset = settings.preset if rule is None else rule.preset
        lateral_preset = None if settings.lateral is None else (
            settings.lateral.preset if rule is None or rule.lateral_preset is None else rule.lateral_preset)
        overrides = settings.overrides()
        mass_from: Literal["participant", "experiment", "preset"] = (
            "participant" if record.mass is not None
            else "experiment" if "rider_mass" in overrides else "preset")
        if record.mass is not None:
            overrides["rider_mass"] = record.mass
        params = bicycle if rule is None and record.mass is None else \
            PRESETS[preset].with_overrides(**overrides)
        whipple = lateral
        if settings.lateral is not None and lateral_preset != settings.lateral.preset:
            if "preset" in settings.lateral.model_fields_set:
                raise document.error(f"the protocol's bicycle_by_participant rule {rule_number} "
                                     f"chooses {lateral_preset} for participant {entry}; leave this "
                                     "out", ("bicycle", "lateral", "preset"), value=settings.lateral.preset)
            whipple = WHIPPLE_PRESETS[lateral_preset or settings.lateral.preset].with_overrides(
                **settings.lateral.overrides)
        vehicles.append(ParticipantVehicle(preset, rule_number, lateral_preset, params.rider_mass,
                                           mass_from, params, whipple, None))
    return tuple(vehicles)


def _matching_rule(document: YamlDocument, rules: list[BicycleRule], site: Site | None, index: int,
                   record: ParticipantRecord) -> tuple[int | None, BicycleRule | None]:
    """The first rule of ``bicycle_by_participant`` that matches the participant."""
    if not rules or site is None:
        return None, None
    tests = (("age", "min_age", "max_age", "years"), ("height", "min_height", "max_height", "m"))
    for number, rule in enumerate(rules):
        matches = True
        for name, low, high, unit in tests:
            bottom, top = getattr(rule, low), getattr(rule, high)
            if bottom is None and top is None:
                continue
            value = getattr(record, name)
            if value is None:
                raise document.error(f"has no {name} [{unit}], which rule {number} of the protocol's "
                                     f"bicycle_by_participant tests ({_place(site, (number,))}); "
                                     f"give it", ("participants", index), value=record.id)
            if (bottom is not None and value < bottom) or (top is not None and value > top):
                matches = False
        if rule.group is not None:
            if record.group is None:
                raise document.error(f"has no group, which rule {number} of the protocol's "
                                     f"bicycle_by_participant tests ({_place(site, (number,))}); "
                                     "give it", ("participants", index), value=record.id)
            matches = matches and record.group == rule.group
        if matches:
            return number, rule
    raise document.error(f"matches no rule of the protocol's bicycle_by_participant ({_place(site, ())}); "
                         "add a last rule without bounds for everyone else",
                         ("participants", index), value=record.id)


def _place(site: Site, loc: tuple[int | str, ...]) -> str:
    """``file:line`` of ``loc`` in ``site``."""
    return f"{site.document.path}:{site.line_of(loc)}"


def _motorcycle_for(document: YamlDocument, experiment: Experiment, index: int, record: ParticipantRecord,
                    motorcycle: MotorcycleSetup) -> ParticipantVehicle:
    settings = experiment.motorcycle
    preset = settings.longitudinal_preset if settings is not None else "YamahaRD125"
    given = settings is not None and "rider_mass" in settings.longitudinal_overrides
    if record.mass is None:
        return ParticipantVehicle(preset, None, None, motorcycle.longitudinal.rider_mass,
                                  "experiment" if given else "preset", None, None, motorcycle)
    try:
        longitudinal = motorcycle.longitudinal.with_overrides(rider_mass=record.mass)
    except InputError as exc:
        raise document.error(exc.problem, ("participants", index, "mass"), value=record.mass) from None
    mine = dataclasses.replace(motorcycle, longitudinal=longitudinal)
    return ParticipantVehicle(preset, None, None, record.mass, "participant", None, None, mine)


def _check_vehicle(document: YamlDocument, experiment: Experiment) -> None:
    """Exactly one vehicle section, the one the rider rides, and one that does what the
    rider's settings ask of it."""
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
    if (isinstance(experiment.rider, RiderSettings) and experiment.rider.balance_noise > 0.0
            and (bicycle is None or bicycle.lateral is None)):
        raise document.error("the rider's lean torque needs a leaning bicycle (bicycle.lateral), "
                             "and this one does not lean; leave it out or add bicycle.lateral",
                             ("rider", "balance_noise"), value=experiment.rider.balance_noise)
    if (experiment.rig is not None and experiment.rig.handlebar is not None and bicycle is not None
            and bicycle.lateral is None):
        raise document.error("a handlebar unit steers a leaning bicycle (bicycle.lateral), and "
                             "this one does not lean: nothing would use the handlebar; leave it "
                             "out or add bicycle.lateral", ("rig", "handlebar"), has_value=False)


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
    # Only a rig's handlebar unit measures a steer angle; the synthetic rider steers by
    # torque. Left out, steer_input follows the rig.
    handlebar = experiment.rig is not None and experiment.rig.handlebar is not None
    if settings.steer_input == "angle" and not handlebar:
        raise document.error("steering by angle needs a handlebar unit that measures the bar "
                             "(rig.handlebar); without one the synthetic rider steers by torque",
                             ("bicycle", "lateral", "steer_input"), value="angle")
    if handlebar and "steer_input" in settings.model_fields_set and settings.steer_input == "torque":
        raise document.error("a handlebar unit steers the bicycle by the angle it measures; set it "
                             "to angle or leave it out", ("bicycle", "lateral", "steer_input"),
                             value="torque")
    try:
        return WHIPPLE_PRESETS[settings.preset].with_overrides(**settings.overrides)
    except InputError as exc:
        field = exc.field or ""
        raise document.error(exc.problem, ("bicycle", "lateral", "overrides", field),
                             value=settings.overrides.get(field)) from None


def _check_rig(document: YamlDocument, experiment: Experiment, bicycle: LongitudinalParams | None,
               dt: float) -> None:
    """Build the rig's units once, so that what their settings' bounds cannot check (a loop
    period that is no whole number of ticks, a current loop too fast for the motor) is
    refused at its place in the file."""
    from bikesim.rig.build import build_handlebar, build_pedal

    rig = experiment.rig
    if rig is None:
        return
    if bicycle is None:
        raise document.error("the rig's pedal and handlebar units are a bicycle's; this experiment "
                             "rides a motorcycle", ("rig",), has_value=False)
    pedal, handlebar = rig.pedal, rig.handlebar
    try:
        part = "pedal"
        if pedal is not None:
            build_pedal(pedal, bicycle, dt)
        part = "handlebar"
        if handlebar is not None:
            build_handlebar(handlebar, dt)
    except InputError as exc:
        field = exc.field or ""
        loc: tuple[str, ...] = ("rig", part, *(("timing",) if field in ("loop_period", "latency")
                                               else ()), *((field,) if field else ()))
        raise document.error(exc.problem, loc, value=exc.value, has_value=exc.has_value) from None


def _check_timing(document: YamlDocument, experiment: Experiment) -> Clock:
    dt_ns = seconds_to_ns(experiment.timestep)
    if dt_ns <= 0 or seconds_to_ns(experiment.timestep) % 1000:
        raise document.error("must be a whole number of microseconds", ("timestep",),
                             value=experiment.timestep)
    clock = Clock(dt_ns)
    step_ns = seconds_to_ns(experiment.traffic.step_length)
    if step_ns % dt_ns or step_ns % STEP_LENGTH_RESOLUTION_NS:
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
    platform = experiment.platform
    if platform is not None and seconds_to_ns(platform.period) % dt_ns:
        raise document.error(f"must be an integer multiple of the timestep {experiment.timestep:g} s",
                             ("platform", "period"), value=platform.period)
    samples_per_scene = experiment.output.log_rate_hz / experiment.output.scene_rate_hz
    if samples_per_scene < 1 - 1e-9 or abs(samples_per_scene - round(samples_per_scene)) > 1e-9:
        raise document.error(f"the logging rate {experiment.output.log_rate_hz:g} Hz must be an "
                             f"integer multiple of it", ("output", "scene_rate_hz"),
                             value=experiment.output.scene_rate_hz)
    return clock


