"""The participant's view of a session's trials: the scene stream each trial sends to the
session's view server (:mod:`bikesim.display`)."""

from __future__ import annotations

from typing import TYPE_CHECKING

from bikesim.display.stream import SceneStream, display_period_ticks
from bikesim.display.world import RiddenVehicle, eye_height, world_message
from bikesim.foundation.network import read_lanes

if TYPE_CHECKING:
    from bikesim.display.link import ViewServer
    from bikesim.protocol.load import LoadedExperiment
    from bikesim.protocol.planning import TrialPlan


def scene_stream(loaded: LoadedExperiment, plan: TrialPlan, participant: str,
                 server: ViewServer) -> SceneStream:
    """The stream of ``participant``'s trial ``plan`` (of ``loaded``, as the participant
    rides it) to ``server``."""
    experiment = loaded.experiment
    settings = experiment.display
    scenario = loaded.scenario
    dt = loaded.clock.dt
    period_ticks = display_period_ticks(settings.rate_hz, dt)
    if loaded.motorcycle is not None:
        ridden = RiddenVehicle("motorcycle", loaded.motorcycle.length, loaded.motorcycle.width)
    else:
        assert experiment.bicycle is not None
        ridden = RiddenVehicle("bicycle", experiment.bicycle.length, experiment.bicycle.width)
    index = loaded.participant_index(participant)
    trial = {"experiment": experiment.name, "participant": participant, "index": plan.index}
    platform = experiment.platform
    eye = eye_height(settings, None if platform is None else platform.head_height)
    # The roadside is the participant's: the same trees in every trial of theirs.
    world = world_message(trial, read_lanes(scenario.net_file).values(), scenario.crossings,
                          scenario.path, ridden, settings, 1.0 / (period_ticks * dt),
                          roadside_seed=(experiment.seed * 1_000_003 + index) % 2**31, eye=eye)
    patch = settings.sync_patch
    return SceneStream(server, world, period_ticks, dt, eye, 0.5 * ridden.length,
                       None if patch is None else max(1, round(patch.period_s / dt)))
