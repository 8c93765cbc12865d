"""Hands off: on each unit a released handlebar settles without a limit cycle, the steer angle
below 0.1° within 2 s of a 10° release. The active units render the Whipple benchmark bicycle's
steer torque (Meijaard et al. 2007, second row of the canonical equation) at 5 m/s with the
frame held upright, as on a fixed-base rig; the passive unit renders nothing but its spring."""

from __future__ import annotations

import numpy as np
import pytest

from bikesim.rig.handlebars.base import HandlebarUnit
from bikesim.rig.handlebars.dc_motor import DcMotorHandlebar, DcMotorHandlebarParams, Eq28Decomposition
from bikesim.rig.handlebars.mr_clutch import MRClutchHandlebar, MRClutchHandlebarParams
from bikesim.rig.handlebars.passive_spring import PassiveSpringHandlebar, PassiveSpringParams
from bikesim.vehicles.whipple import meijaard2007
from tests.rig.conftest import hands_off

DT = 1e-3
M22 = Eq28Decomposition(meijaard2007()).steer_inertia


def _unit(kind: str) -> HandlebarUnit:
    if kind == "dc_motor":
        return DcMotorHandlebar(DcMotorHandlebarParams(model_steer_inertia=M22), DT)
    if kind == "mr_clutch":
        return MRClutchHandlebar(MRClutchHandlebarParams(model_steer_inertia=M22), DT)
    return PassiveSpringHandlebar(PassiveSpringParams(), DT)


@pytest.mark.parametrize("kind", ["dc_motor", "mr_clutch", "passive_spring"])
def test_released_handlebar_settles(kind: str) -> None:
    angles = np.abs(hands_off(_unit(kind), 5.0, 20.0))
    assert angles[:200].max() == pytest.approx(10.0, abs=0.05)  # released from 10°
    assert angles[100:500].min() < 5.0  # it moves back toward straight ahead
    assert angles[2000:].max() < 0.1
    # No growing oscillation: what is left over the last 10 s is no larger than what is left
    # from 2 to 10 s. (The MR clutch keeps a residual of about 0.013°, two counts of its
    # encoder, where the clutch's stiction and the quantised rate meet; it does not grow.)
    assert angles[10000:].max() <= angles[2000:10000].max()


def test_mr_clutch_bandwidth_is_kwons() -> None:
    """The clutch coil's time constant gives the 2 Hz of Kwon et al. 2001 §3.2, and 5 N·m."""
    params = MRClutchHandlebarParams()
    assert params.clutch.coil_time_constant == pytest.approx(1.0 / (2.0 * np.pi * 2.0))
    assert params.torque_limit == 5.0


def test_dc_motor_limit_is_yin_and_yins() -> None:
    """±9 N·m at the handlebar (Yin & Yin 2007 §4): a huge demand saturates at 9 N·m both ways."""
    unit = DcMotorHandlebar(DcMotorHandlebarParams(model_steer_inertia=M22).ideal(), DT)
    for sign in (1.0, -1.0):
        unit.reset(0.0)
        unit.step(0.0, sign * 100.0)
        unit.step(0.0, sign * 100.0)
        assert unit.out[6] == pytest.approx(-sign * 9.0)
        assert unit.out[9] == 1.0


def test_eq28_parts_add_up_to_the_required_torque() -> None:
    from bikesim.vehicles.lateral import WhippleLateral

    params = meijaard2007()
    parts = Eq28Decomposition(params).parts(0.05, -0.1, 0.2, 0.4, -1.0, 2.0, 4.0)
    lateral = WhippleLateral(params)
    expected = lateral.required_steer_torque(0.05, 0.2, -1.0, (-0.1, 0.4, 2.0), 4.0)
    assert parts.total == pytest.approx(expected, rel=1e-12)
    assert parts.gravitational != 0.0 and parts.road_reaction != 0.0 and parts.gyroscopic != 0.0
