"""A unit at rest skips its ticks and catches up exactly: resting, then fast-forwarding,
leaves every unit in the very state that stepping every tick gives."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest

from bikesim.rig.build import build_handlebar, build_pedal
from bikesim.rig.handlebars.base import HandlebarUnit
from bikesim.rig.pedals.base import PedalUnit
from bikesim.rig.settings import RigSettings
from bikesim.vehicles.longitudinal import PRESETS

DT = 1e-3
BIKE = PRESETS["Hank24in"]
PEDALS = ("flywheel_drag", "motor_generator", "servo_brake")
HANDLEBARS = ("dc_motor", "mr_clutch", "passive_spring")


def unit(kind: str, ideal: bool) -> PedalUnit | HandlebarUnit:
    part = "pedal" if kind in PEDALS else "handlebar"
    settings = RigSettings.model_validate({part: {"unit": kind, "ideal": ideal}})
    if settings.pedal is not None:
        return build_pedal(settings.pedal, BIKE, DT)
    assert settings.handlebar is not None
    return build_handlebar(settings.handlebar, DT, 0.15)


def stepper(u: PedalUnit | HandlebarUnit) -> Callable[[float], None]:
    """One tick with a rider input of ``x`` (pedal torque [N·m] or steer torque [N·m])."""
    if isinstance(u, PedalUnit):
        model = {"v": 0.0}

        def pedal(x: float) -> None:
            u.step(x, 0.0, model["v"], 0.0)
            model["v"] = float(u.out[1])  # the rig's own speed stands in for the model's
        return pedal
    return lambda x: u.step(x, 0.0)


def profile(k: int) -> float:
    """Pushing after the rest: a pedalling-like torque."""
    return 20.0 + 10.0 * math.sin(2.0 * math.pi * k * DT) if k < 1500 else 0.0


@pytest.mark.parametrize("ideal", [False, True])
@pytest.mark.parametrize("kind", PEDALS + HANDLEBARS)
def test_resting_then_fast_forwarding_is_stepping_every_tick(kind: str, ideal: bool) -> None:
    rest_ticks = 3217  # not a multiple of any loop period or delay
    stepped = unit(kind, ideal)
    push = stepper(stepped)
    for _ in range(rest_ticks):
        push(0.0)
    rested = unit(kind, ideal)
    rest_push = stepper(rested)
    ticks = 0
    while not rested.rest_step(lambda: rest_push(0.0)):
        ticks += 1
        assert ticks < 100, "the unit never comes to rest from its reset"
    rested.fast_forward(rest_ticks - ticks - 1)
    assert np.array_equal(rested._S, stepped._S)
    rested.moved()
    moved = 0.0
    for k in range(3000):
        push(profile(k))
        rest_push(profile(k))
        assert np.array_equal(rested.out, stepped.out), k
        moved = max(moved, float(np.abs(stepped.out).max()))
    assert np.array_equal(rested._S, stepped._S)
    assert moved > 1e-3  # the profile did move the unit


@pytest.mark.parametrize("kind", PEDALS + HANDLEBARS)
def test_a_moving_unit_does_not_rest(kind: str) -> None:
    moving = unit(kind, False)
    push = stepper(moving)
    for k in range(500):
        push(profile(k))
    # The rider lets go: the unit coasts, its bar swings or its flywheel spins down, and
    # it is not at rest for a while.
    assert not moving.rest_step(lambda: push(0.0))
