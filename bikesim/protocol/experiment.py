"""The experiment file: what is run, on which street, with which bicycle and rider.

Every field is documented with its unit; unknown keys are errors. See
``experiments/demo.yaml`` for a complete example.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field, StringConstraints, field_validator

from bikesim.protocol.base import StrictModel
from bikesim.traffic.streams import GapDefinition, VehicleTypeName

Name = Annotated[str, StringConstraints(pattern=r"^[A-Za-z0-9][A-Za-z0-9_.-]*$", max_length=64)]
"""A name that is safe as a folder name: letters, digits, ``_``, ``.`` and ``-``."""

PresetName = Literal["Hank20in", "Hank24in", "Hank26in"]
"""Must name exactly the presets in :data:`bikesim.vehicles.longitudinal.PRESETS`."""


class TrafficSettings(StrictModel):
    """scenario: a folder under ``traffic/`` (found from the experiment file's folder
    upwards); step_length: SUMO's step [s], an integer multiple of the base step.

    ego: whether the rider's bicycle is a vehicle in SUMO while it is on the road:
    ``off``; ``non_yielding`` (SUMO sees it, the designed vehicles ignore it, so every
    designed arrival stays exact); ``yielding`` (SUMO's car-following acts: a car
    brakes for a bicycle in its lane, and its achieved gaps differ from the design).
    on_collision: ``end_trial`` (the outcome is ``collision``) or ``log`` (every
    collision is an event and the trial goes on).
    """

    scenario: str = Field(min_length=1)
    step_length: float = Field(0.01, gt=0, le=1.0)
    ego: Literal["off", "non_yielding", "yielding"] = "non_yielding"
    on_collision: Literal["end_trial", "log"] = "end_trial"


WhipplePresetName = Literal["Meijaard2007", "Meijaard2007Scaled20in", "Meijaard2007Scaled24in",
                            "Meijaard2007Scaled26in"]
"""Must name exactly the presets in :data:`bikesim.vehicles.whipple.PRESETS`."""


class LateralSettings(StrictModel):
    """Lean and steer from the Whipple model (Meijaard et al. 2007).

    preset: a parameter set of :mod:`bikesim.vehicles.whipple`; overrides: any of its
    25 parameters by the paper's symbol (SI units); steer_input: ``torque`` (a synthetic
    rider steers by torque) or ``angle`` (a rig measures the handlebar angle).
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


class RiderSettings(StrictModel):
    """The synthetic critical-gap rider (:mod:`bikesim.riders.critical_gap`).

    critical_gap [s]; reaction_time [s]; pedal_torque [N·m]; max_cadence_rpm [rev/min];
    torque_ripple [-]: how much the torque varies over the pedal stroke, ``T·(1 − a·cos 2θ)``
    with θ the crank angle from top dead centre (0: constant);
    balance_noise: standard deviation of the rider's lean torque on a leaning bicycle [N·m];
    period: how often the rider perceives and adjusts its pedalling [s], an integer
    multiple of the timestep (100 Hz by default: human control is far slower, and
    the push-off itself is scheduled exactly at the go time).
    """

    model: Literal["critical_gap"] = "critical_gap"
    period: float = Field(0.01, gt=0, le=0.1)
    balance_noise: float = Field(0.0, ge=0, le=20, description="N·m, on a leaning bicycle")
    critical_gap: float = Field(gt=0, le=30)
    reaction_time: float = Field(0.5, ge=0, le=5)
    pedal_torque: float = Field(gt=0, le=200)
    max_cadence_rpm: float = Field(80.0, gt=0, le=200)
    torque_ripple: float = Field(0.0, ge=0, le=1)


class LaneStream(StrictModel):
    """One lane's gap-controlled stream.

    lag: trial start → first vehicle's front at the conflict point [s]; gaps
    [s] in the sense of ``gap_definition``; speed [m/s], kept by every vehicle;
    vehicle: type; vehicle_length/vehicle_width [m] override the type's size.
    """

    lag: float = Field(ge=0, le=600)
    gaps: list[Annotated[float, Field(gt=0, le=600)]] = Field(default_factory=list,
                                                              max_length=1000)
    speed: float = Field(gt=0, le=50)
    vehicle: VehicleTypeName = "car"
    vehicle_length: float | None = Field(None, gt=0.5, le=25)
    vehicle_width: float | None = Field(None, gt=0.3, le=3)
    gap_definition: GapDefinition = "rear_to_front"


class TrialSettings(StrictModel):
    """One trial: a stream for every lane of the scenario, and a timeout [s]."""

    lanes: dict[Name, LaneStream] = Field(min_length=1)
    timeout: float = Field(60.0, gt=0, le=3600)


class OutputSettings(StrictModel):
    """folder: where ``<experiment>/<participant>/trial-NNN.mcap`` go (relative to the
    current folder); log_rate_hz: sampling rate of the state channels [Hz]."""

    folder: str = Field("runs", min_length=1)
    log_rate_hz: float = Field(100.0, gt=0, le=1000)


class Experiment(StrictModel):
    """A whole experiment file. timestep: the master's base step [s]."""

    name: Name
    description: str = ""
    seed: int = Field(ge=0, lt=2**63)
    timestep: float = Field(0.001, gt=0, le=0.1)
    traffic: TrafficSettings
    bicycle: BicycleSettings = BicycleSettings()
    rider: RiderSettings
    participants: list[Name] = Field(default_factory=lambda: ["P01"], min_length=1)
    trials: list[TrialSettings] = Field(min_length=1, max_length=10000)
    output: OutputSettings = OutputSettings()

    @field_validator("participants")
    @classmethod
    def _unique_participants(cls, ids: list[str]) -> list[str]:
        seen: set[str] = set()
        for participant in ids:
            if participant in seen:
                raise ValueError(f"participant {participant!r} is listed twice")
            seen.add(participant)
        return ids
