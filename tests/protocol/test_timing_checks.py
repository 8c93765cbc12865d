"""Load-time checks that keep a valid-looking experiment from measuring the wrong thing."""

from __future__ import annotations

from pathlib import Path

import pytest

from bikesim.errors import InputError
from bikesim.protocol.load import load_experiment
from tests.conftest import DEMO, TWO_LANE_STREET


def demo_with(tmp_path: Path, old: str, new: str) -> Path:
    text = DEMO.read_text().replace("  scenario: traffic/two-lane-street\n",
                                    f"  scenario: {TWO_LANE_STREET}\n")
    assert text.count(old) == 1
    path = tmp_path / "demo.yaml"
    path.write_text(text.replace(old, new))
    return path


def test_a_rider_slower_than_the_traffic_is_refused(tmp_path: Path) -> None:
    # It would miss the vehicles passing between two of its looks.
    path = demo_with(tmp_path, "  max_cadence_rpm: 80\n", "  max_cadence_rpm: 80\n  period: 0.02\n")
    with pytest.raises(InputError, match="at most SUMO's step") as caught:
        load_experiment(path)
    assert caught.value.field == "rider.period"


def test_a_critical_gap_longer_than_the_road_shows_traffic_is_refused(tmp_path: Path) -> None:
    # 200 m of approach at 11.2 m/s shows a vehicle for 17.9 s; a 20 s critical gap
    # would judge vehicles that are not yet on the road as no vehicle at all.
    path = demo_with(tmp_path, "  critical_gap: 3.5        # s", "  critical_gap: 20.0")
    with pytest.raises(InputError, match=r"in view for only 17\.86 s") as caught:
        load_experiment(path)
    assert caught.value.field == "trials[0].lanes.near.speed"


def test_steering_by_angle_without_a_rig_is_refused_at_load(tmp_path: Path) -> None:
    path = demo_with(tmp_path, "  gear_ratio: 2.0", "  gear_ratio: 2.0\n  lateral: {steer_input: angle}")
    with pytest.raises(InputError, match="needs a handlebar unit") as caught:
        load_experiment(path)
    assert caught.value.field == "bicycle.lateral.steer_input"
