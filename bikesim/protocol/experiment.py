"""The experiment file: what is run, on which street, with which bicycle and rider.

Every field is documented with its unit; unknown keys are errors. See
``experiments/demo.yaml`` for a complete example.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import Discriminator, Field, Tag, field_validator, model_validator

from bikesim.display.settings import DisplaySettings
from bikesim.foundation.limits import MAX_TIMEOUT
from bikesim.foundation.model import StrictModel
from bikesim.foundation.names import Name as Name
from bikesim.foundation.names import PresetName as PresetName
from bikesim.foundation.names import WhipplePresetName as WhipplePresetName
from bikesim.foundation.streams import GapDefinition, VehicleTypeName
from bikesim.protocol.protocol import (
    ParticipantEntry,
    ParticipantRecord,
    ProtocolReference,
    participant_record,
)
from bikesim.riders.population import PopulationSettings
from bikesim.rig.platform.settings import PlatformSettings
from bikesim.rig.settings import RigSettings


class TrafficSettings(StrictModel):
    """scenario: a folder under ``traffic/`` (found from the experiment file's folder
    upwards); step_length: SUMO's step [s], a whole number of milliseconds and an integer
    multiple of the base step.

    ego: whether the rider's bicycle is a vehicle in SUMO while it is on the road:
    ``off``; ``non_yielding`` (SUMO sees it, the designed vehicles ignore it, so every
    designed arrival stays exact); ``yielding`` (SUMO's car-following acts: a car
    brakes for a bicycle in its lane, and its achieved gaps differ from the design).
    on_collision: ``end_trial`` (the outcome is ``collision``) or ``log`` (every
    collision is an event and the trial goes on).
    witness: SUMO as a witness (costs about half again a trial's time): induction
    loops at the conflict points whose times go beside bikesim's arrivals and passes,
    and, with the ego in SUMO, SUMO's own collision detection with lateral positions
    (its sublane model) beside bikesim's geometric one.
    """

    scenario: str = Field(min_length=1)
    step_length: float = Field(0.01, gt=0, le=1.0)
    ego: Literal["off", "non_yielding", "yielding"] = "non_yielding"
    on_collision: Literal["end_trial", "log"] = "end_trial"
    witness: bool = False


class LateralSettings(StrictModel):
    """Lean and steer from the Whipple model (Meijaard et al. 2007).

    preset: a parameter set of :mod:`bikesim.vehicles.whipple`; overrides: any of its
    25 parameters by the paper's symbol (SI units); steer_input: ``torque`` (the synthetic
    rider steers by torque: the only way without a handlebar unit) or ``angle`` (the bar's
    angle, which the rig's handlebar unit measures, steers the model: the only way with one,
    ``rig.handlebar``); left out, it follows the rig. A participant on ``bikesim run --rig``
    has their hands on a real bar and always steers by its angle.
    """

    preset: WhipplePresetName = "Meijaard2007Scaled24in"
    overrides: dict[str, float] = Field(default_factory=dict)
    steer_input: Literal["torque", "angle"] = "torque"


class BicycleSettings(StrictModel):
    """A preset of :mod:`bikesim.vehicles.longitudinal` plus overrides (SI units).

    length/width: the bicycle's footprint [m] for lane entry, exit and collisions.
    """

    preset: PresetName = "Hank24in"
    integrator: Literal["rk4", "euler"] = "rk4"
    lateral: LateralSettings | None = None
    length: float = Field(1.75, gt=0.5, le=3.0)
    width: float = Field(0.6, gt=0.2, le=1.5)
    rider_mass: float | None = Field(None, gt=0, le=250)
    bike_mass: float | None = Field(None, gt=0, le=100)
    wheel_radius: float | None = Field(None, gt=0.1, le=0.5)
    front_wheel_inertia: float | None = Field(None, ge=0, le=1)
    rear_wheel_inertia: float | None = Field(None, ge=0, le=1)
    air_density: float | None = Field(None, gt=0, le=2)
    drag_coefficient: float | None = Field(None, ge=0, le=3)
    frontal_area: float | None = Field(None, ge=0, le=2)
    wheel_drag_area: float | None = Field(None, ge=0, le=0.5)
    rolling_coefficient: float | None = Field(None, ge=0, le=0.1)
    bearing_friction: float | None = Field(None, ge=0, le=10)
    bearing_viscous: float | None = Field(None, ge=0, le=1)
    grade: float | None = Field(None, ge=-0.3, le=0.3, description="rad, positive uphill")
    gear_ratio: float | None = Field(None, gt=0, le=10)
    drivetrain_efficiency: float | None = Field(None, gt=0, le=1)

    def overrides(self) -> dict[str, float]:
        """The longitudinal parameters this file sets explicitly."""
        skip = {"preset", "integrator", "lateral", "length", "width"}
        return {key: value for key, value in self.model_dump().items()
                if key not in skip and value is not None}


MotorcycleLongitudinalPresetName = Literal["YamahaRD125"]
"""Must name exactly the presets in :data:`bikesim.vehicles.motorcycle.LONGITUDINAL_PRESETS`."""

MotorcycleLateralPresetName = Literal["Sharp1971"]
"""Must name exactly the presets in :data:`bikesim.vehicles.motorcycle.LATERAL_PRESETS`."""

MOTORCYCLE_WIDTH = 0.8
"""m; the default footprint width of a motorcycle: about the handlebar span of a small
road machine such as the Yamaha RD125 (assumed, not sourced), wider than its tyres
and tank."""

MOTORCYCLE_LENGTH = (0.5, 4.0)
"""m; a motorcycle's footprint length lies in (low, high], given or from its geometry."""


class MotorcycleSettings(StrictModel):
    """The motorcycle of Arioui et al. (2010), doi:10.1109/TMECH.2009.2035499
    (:class:`bikesim.vehicles.motorcycle_vehicle.MotorcycleVehicle`).

    longitudinal_preset: a parameter set of eq. 36 (engine map, clutch, gearbox, tyres,
    brakes, aero), :mod:`bikesim.vehicles.motorcycle_longitudinal`; longitudinal_overrides:
    any of its parameters by name, in its units (SI, but for the engine map in rev/min):
    a number, a list of numbers for ``gear_ratios``, a mapping ``{speeds_rpm, throttles,
    torque}`` for ``engine_map``. lateral_preset: the parameters of Sharp's (1971) lateral
    model (eq. 37), :mod:`bikesim.vehicles.motorcycle_lateral`; lateral_overrides: any of
    its 25 parameters by Sharp's symbol (SI units).

    length/width: the footprint [m] for lane entry, exit, collisions and the ego in SUMO;
    length left out is the lateral geometry's ``R_r + wheelbase + R_f``
    (:func:`~bikesim.vehicles.motorcycle_vehicle.footprint_length`, 2.02 m for Sharp's
    machine; the load writes it in), width left out :data:`MOTORCYCLE_WIDTH`. large_lean: gravity acts through
    ``tan φ`` instead of ``φ`` in the roll and steer equations (exact steady turns).
    """

    longitudinal_preset: MotorcycleLongitudinalPresetName = "YamahaRD125"
    longitudinal_overrides: dict[str, Any] = Field(default_factory=dict)
    lateral_preset: MotorcycleLateralPresetName = "Sharp1971"
    lateral_overrides: dict[str, float] = Field(default_factory=dict)
    length: float | None = Field(None, gt=MOTORCYCLE_LENGTH[0], le=MOTORCYCLE_LENGTH[1])
    width: float = Field(MOTORCYCLE_WIDTH, gt=0.3, le=2.0)
    large_lean: bool = True


MOTORCYCLE_RIDER = "motorcycle_critical_gap"
"""``rider.model`` of the synthetic motorcyclist."""


class GapChoiceSettings(StrictModel):
    """How a synthetic rider chooses a gap and when it goes
    (:class:`bikesim.riders.critical_gap.GapJudge`).

    critical_gap [s]: the gap it takes half the time (every time, without decision
    noise); decision_noise [s]: the scale of the logistic acceptance probability
    ``1/(1 + exp(−(gap − critical_gap)/decision_noise))`` (0: it takes exactly the gaps
    of at least critical_gap); reaction_time [s]: from a gap opening to pushing off (the
    least delay when start_delay is given); start_delay [s]: the mean of that delay when
    it varies from trial to trial, reaction_time plus an exponential variate (at least
    reaction_time; left out, the delay is always reaction_time).
    """

    critical_gap: float = Field(gt=0, le=30)
    decision_noise: float = Field(0.0, ge=0, le=5)
    reaction_time: float = Field(0.5, ge=0, le=5)
    start_delay: float | None = Field(None, ge=0, le=10)

    @model_validator(mode="after")
    def _delay_after_reaction(self) -> GapChoiceSettings:
        if self.start_delay is not None and self.start_delay < self.reaction_time:
            raise ValueError(f"start_delay ({self.start_delay:g} s) must be at least reaction_time "
                             f"({self.reaction_time:g} s), the least delay")
        return self


class RiderSettings(GapChoiceSettings):
    """The synthetic critical-gap rider of a bicycle (:mod:`bikesim.riders.critical_gap`).

    critical_gap, decision_noise, reaction_time, start_delay: :class:`GapChoiceSettings`;
    pedal_torque [N·m]; max_cadence_rpm [rev/min];
    torque_ripple [-]: how much the torque varies over the pedal stroke, ``T·(1 − a·cos 2θ)``
    with θ the crank angle from top dead centre (0: constant);
    balance_noise: standard deviation of the rider's lean torque [N·m], only on a leaning
    bicycle (``bicycle.lateral``);
    period: how often the rider perceives and adjusts its pedalling [s], an integer
    multiple of the timestep and at most SUMO's step (100 Hz by default: human control is
    far slower, and the push-off itself is scheduled exactly at the go time).
    """

    model: Literal["critical_gap"] = "critical_gap"
    period: float = Field(0.01, gt=0, le=0.1)
    balance_noise: float = Field(0.0, ge=0, le=20, description="N·m, on a leaning bicycle")
    pedal_torque: float = Field(gt=0, le=200)
    max_cadence_rpm: float = Field(80.0, gt=0, le=200)
    torque_ripple: float = Field(0.0, ge=0, le=1)

    @field_validator("model", mode="before")
    @classmethod
    def _known_model(cls, model: Any) -> Any:
        # Any model name other than the motorcycle rider's lands here (see _rider_kind).
        if model != "critical_gap":
            raise ValueError(f"must be critical_gap (pedals a bicycle) or {MOTORCYCLE_RIDER} "
                             "(rides a motorcycle)")
        return model


class MotorcycleRiderSettings(GapChoiceSettings):
    """The synthetic critical-gap motorcyclist (:mod:`bikesim.riders.motorcycle_rider`).

    The gap judgement is the bicycle rider's (:class:`GapChoiceSettings`), the delay
    ending with letting the clutch out. It then launches from rest and cruises at
    cruise_speed [m/s] (:class:`~bikesim.riders.motorcycle_controls.LaunchCruise`), at
    least 1 m/s so that the speed controller's 0.5 m/s dead band lets it go, and steers
    along the straight crossing path with Arioui et al.'s (2010) eq. 41 lean rider
    (:class:`~bikesim.riders.motorcycle_controls.PathSteering`), feet down below the
    lowest design speed (4 m/s). steer_noise: standard deviation of a steer torque [N·m]
    added each period while it balances, drawn from the trial's generator (a real rider's
    unsteadiness). period: how often it perceives and works the controls [s], an integer
    multiple of the timestep and at most SUMO's step.
    """

    model: Literal["motorcycle_critical_gap"]
    period: float = Field(0.01, gt=0, le=0.1)
    cruise_speed: float = Field(ge=1.0, le=50)
    steer_noise: float = Field(0.0, ge=0, le=50, description="N·m, while balancing")


def _rider_kind(value: Any) -> str:
    """The rider model's tag. The tags name no key of a rider, so an error's field path
    (from which the tag is dropped) is the file's; a model that is neither rider's is
    refused by :meth:`RiderSettings._known_model` at ``rider.model``."""
    model = value.get("model") if isinstance(value, dict) else getattr(value, "model", None)
    return "motorcycle rider" if model == MOTORCYCLE_RIDER else "bicycle rider"


AnyRider = Annotated[Annotated[RiderSettings, Tag("bicycle rider")]
                     | Annotated[MotorcycleRiderSettings, Tag("motorcycle rider")],
                     Discriminator(_rider_kind)]
"""``rider``: the bicycle's rider unless ``model`` names the motorcyclist."""


Gap = Annotated[float, Field(gt=0, le=600)]
"""A gap or headway [s] (in the sense of the lane's ``gap_definition``)."""


class VehicleSettings(StrictModel):
    """The vehicle and speed of one vehicle (an entry of ``vehicles``) or of a segment's vehicles.

    vehicle: type, one of car, van, truck, bus, motorcycle; vehicle_length/vehicle_width [m]
    override its size; speed [m/s], kept by the vehicle from its insertion on. A field left
    out is inherited: a vehicle's entry from its segment, a segment from its lane. A type
    given here comes with its own size, unless vehicle_length/vehicle_width are given with
    it; a size given without a type resizes the inherited type. The speed may be at most the
    type's top speed (SUMO's default for its vehicle class, ``VEHICLE_TYPES``) and the
    lane's speed limit in the scenario's network.
    """

    vehicle: VehicleTypeName | None = None
    vehicle_length: float | None = Field(None, gt=0.5, le=25)
    vehicle_width: float | None = Field(None, gt=0.3, le=3)
    speed: float | None = Field(None, gt=0, le=50)


class TargetSettings(StrictModel):
    """A target gap embedded in a run of smaller, uncrossable filler gaps.

    gap: the target [s]; filler: every filler gap [s], shorter than the target;
    before/after: how many filler gaps come before and after the target. The segment
    has ``before + 1 + after`` gaps; the target is the one after the first ``before``.
    """

    gap: Gap
    filler: Gap
    before: int = Field(ge=0, le=1000)
    after: int = Field(ge=0, le=1000)


class BackgroundSettings(StrictModel):
    """``count`` background gaps [s] drawn from a distribution when the trial is planned.

    distribution ``shifted_exponential``: each gap is ``minimum`` plus an exponential
    variate, with the gaps' mean ``mean`` (so ``minimum < mean``); distribution ``choice``:
    each gap is one of ``values``, all equally likely.

    The draws come from the trial's seed (DESIGN.md, Randomness): the lane's own
    generator is built from ``SeedSequence([experiment seed, participant index, trial
    number], spawn_key=(0, lane index))`` (trial number from 1, lane index in crossing
    order), i.e. the lane's child of the first child of the trial's seed sequence, so
    the same participant and trial always get the same gaps, and no other random draw
    of the trial changes. Each gap uses one uniform variate (inverse transform), and a
    shifted exponential's is rounded up to the millisecond (a choice is one of ``values`` as
    given), so the plan is the same on any machine.
    """

    distribution: Literal["shifted_exponential", "choice"]
    count: int = Field(ge=1, le=1000)
    minimum: float | None = Field(None, ge=0, le=600)
    mean: float | None = Field(None, gt=0, le=600)
    values: list[Gap] | None = Field(None, min_length=1, max_length=1000)


class StreamSegment(StrictModel):
    """A run of consecutive gaps of a lane's stream: exactly one of

    gaps: listed gaps [s]; target: a target gap in filler gaps (:class:`TargetSettings`);
    background: drawn gaps (:class:`BackgroundSettings`).

    vehicle, vehicle_length, vehicle_width, speed: as in :class:`VehicleSettings`, for the
    vehicles that close this segment's gaps (one per gap); left out, the lane's.
    """

    gaps: list[Gap] | None = Field(None, min_length=1, max_length=1000)
    target: TargetSettings | None = None
    background: BackgroundSettings | None = None
    vehicle: VehicleTypeName | None = None
    vehicle_length: float | None = Field(None, gt=0.5, le=25)
    vehicle_width: float | None = Field(None, gt=0.3, le=3)
    speed: float | None = Field(None, gt=0, le=50)


class LaneStream(StrictModel):
    """One lane's gap-controlled stream.

    lag: trial start → first vehicle's front at the conflict point [s] (left out only on
    the far lane of a pair, which sets it); gaps [s] in the sense of ``gap_definition``;
    speed [m/s], kept by each vehicle from its insertion on; vehicle: type (car, van, truck,
    bus, motorcycle); vehicle_length/vehicle_width [m] override the type's size (speed and
    vehicle are every vehicle's unless a segment or a ``vehicles`` entry gives its own);
    gap_definition: ``rear_to_front`` (gaps, from the lead vehicle's rear leaving the
    conflict point, timed with that vehicle's own length and speed) or ``front_to_front``
    (headways).

    No vehicle may touch the one ahead from its insertion until its rear is 30 m past the
    conflict point: a headway must exceed its lead vehicle's occupancy (length / speed), and
    a vehicle faster or slower than the one ahead needs a gap long enough not to catch up
    downstream, or to find the faster one still beside it where it enters the road.

    segments: instead of ``gaps``, the stream after the lag as a list of
    :class:`StreamSegment` (listed gaps, an embedded target, drawn background), joined in
    order; each may give its own vehicle and speed.

    vehicles: optionally one :class:`VehicleSettings` per vehicle (the first arrives at
    the lag, then one closes each gap), overriding its segment's and the lane's values.
    """

    lag: float | None = Field(None, ge=0, le=600)
    gaps: list[Gap] = Field(default_factory=list, max_length=1000)
    speed: float = Field(gt=0, le=50)
    vehicle: VehicleTypeName = "car"
    vehicle_length: float | None = Field(None, gt=0.5, le=25)
    vehicle_width: float | None = Field(None, gt=0.3, le=3)
    gap_definition: GapDefinition = "rear_to_front"
    segments: list[StreamSegment] = Field(default_factory=list, max_length=100)
    vehicles: list[VehicleSettings] | None = Field(None, min_length=1, max_length=1001)


class PairSettings(StrictModel):
    """A two-lane pair design: a gap of lane ``near`` and a gap of lane ``far`` open together.

    kind ``aligned``: both gaps open at the same time; ``rolling``: the far lane's gap opens
    ``offset`` [s, > 0] after the near lane's. A gap opens when its lead vehicle's rear leaves
    the lane's conflict point (DESIGN.md, "Gap presented"), for gaps and headways alike.
    near/far: lane names, ``far`` crossed after ``near``; near_gap/far_gap: index of the
    gap in each lane's gaps, from 0 (left out: the lane's one target gap). The pair sets
    the far lane's lag, which that lane must leave out; each lane is the far lane of at most
    one pair.
    """

    kind: Literal["aligned", "rolling"]
    near: Name
    far: Name
    near_gap: int | None = Field(None, ge=0, le=1000)
    far_gap: int | None = Field(None, ge=0, le=1000)
    offset: float | None = Field(None, ge=0, le=60)


class TrialSettings(StrictModel):
    """One trial: a stream for every lane of the scenario, pair designs across lanes
    (:class:`PairSettings`), and a timeout [s]."""

    lanes: dict[Name, LaneStream] = Field(min_length=1)
    pairs: list[PairSettings] = Field(default_factory=list, max_length=16)
    timeout: float = Field(60.0, gt=0, le=MAX_TIMEOUT)


class OutputSettings(StrictModel):
    """folder: where ``<experiment>/<participant>/trial-NNN.mcap`` go (relative to the
    current folder); log_rate_hz: sampling rate of the state channels [Hz];
    scene_rate_hz: rate of the 3-D replay (``/tf`` and ``/scene``) [Hz], which a person
    watches (25 Hz is video rate) and which costs more per sample than the state
    channels; log_rate_hz must be an integer multiple of it."""

    folder: str = Field("runs", min_length=1)
    log_rate_hz: float = Field(100.0, gt=0, le=1000)
    scene_rate_hz: float = Field(25.0, gt=0, le=1000)


class LabSettings(StrictModel):
    """The lab's other instruments. lsl: open the Lab Streaming Layer outlets
    ``bikesim-events`` (a marker at each of the trial's events) and ``bikesim-state`` (the
    ridden vehicle's state at the log rate) for a ``bikesim run`` session, in simulated runs
    as in real time (:mod:`bikesim.hil.lab`)."""

    lsl: bool = False


class Experiment(StrictModel):
    """A whole experiment file. timestep: the master's base step [s].

    The vehicle is ``bicycle`` (:class:`BicycleSettings`) or ``motorcycle``
    (:class:`MotorcycleSettings`), exactly one, ridden by the matching ``rider``; a file
    that gives neither and whose rider pedals gets the default bicycle (the load checks
    the rest, :func:`bikesim.protocol.load.load_experiment`).

    participants: ids, or records with group, age [years], mass [kg] and height [m]
    (:class:`~bikesim.protocol.protocol.ParticipantRecord`); a participant's index in
    this list seeds its plan, so new participants go at the end. The trials are either
    ``trials`` (each listed, run in order: the simplest protocol, one fixed block) or
    ``protocol`` (:class:`~bikesim.protocol.protocol.ProtocolSettings`, inline or the path
    of a protocol file found from the experiment's folder upwards), exactly one.
    ``rig``: the simulator's pedal and handlebar units between the rider and the bicycle
    (:mod:`bikesim.rig.settings`), if any. ``platform``: the motion platform under the
    rider, if any (:mod:`bikesim.rig.platform.settings`). ``population``: the synthetic participants of
    a batch study (:mod:`bikesim.riders.population`), whose groups draw the rider's
    parameters per participant; ``bikesim run`` rides the listed participants with the
    ``rider`` section as it is. ``display``: the participant's view, for a run with
    ``--view`` (:mod:`bikesim.display.settings`). ``lab``: the lab's other instruments
    (:class:`LabSettings`), if any.
    """

    name: Name
    description: str = ""
    seed: int = Field(ge=0, lt=2**63)
    timestep: float = Field(0.001, gt=0, le=0.1)
    traffic: TrafficSettings
    bicycle: BicycleSettings | None = None
    motorcycle: MotorcycleSettings | None = None
    rider: AnyRider
    participants: list[ParticipantEntry] = Field(default_factory=lambda: ["P01"], min_length=1,
                                                 max_length=10000)
    trials: Annotated[list[TrialSettings], Field(min_length=1, max_length=10000)] | None = None
    protocol: ProtocolReference | None = None
    rig: RigSettings | None = None
    platform: PlatformSettings | None = None
    population: PopulationSettings | None = None
    output: OutputSettings = OutputSettings()
    display: DisplaySettings = DisplaySettings()
    lab: LabSettings | None = None

    @model_validator(mode="before")
    @classmethod
    def _default_bicycle(cls, data: Any) -> Any:
        # Files written before motorcycles existed leave the bicycle out to get the default.
        if isinstance(data, dict) and "bicycle" not in data and "motorcycle" not in data:
            rider = data.get("rider")
            if not (isinstance(rider, dict) and rider.get("model") == MOTORCYCLE_RIDER):
                return {**data, "bicycle": {}}
        return data

    @field_validator("participants")
    @classmethod
    def _unique_participants(cls, ids: list[str]) -> list[str]:
        seen: set[str] = set()
        for participant in ids:
            if participant in seen:
                raise ValueError(f"participant {str(participant)!r} is listed twice")
            seen.add(participant)
        return ids

    def participant(self, participant: str) -> ParticipantRecord:
        """The record of ``participant`` (ValueError when it is not listed)."""
        return participant_record(self.participants[self.participants.index(participant)])
