"""The world message: the road as SUMO's network gives it, and what the view needs of the trial."""

from __future__ import annotations

import itertools
import math

import pytest

from bikesim.display.protocol import VERSION, decode, encode
from bikesim.display.settings import DisplaySettings
from bikesim.display.world import KERB_HEIGHT, RiddenVehicle, eye_height, world_message
from bikesim.foundation.geometry import intersect_path_with_polyline
from bikesim.foundation.network import read_lanes
from bikesim.foundation.streams import VEHICLE_TYPES
from bikesim.record.foxglove_scene import HEAD_HEIGHT, road_scene
from bikesim.traffic.scenario import load_scenario
from tests.conftest import TWO_LANE_STREET


@pytest.fixture(scope="module")
def world() -> dict:
    scenario = load_scenario(TWO_LANE_STREET)
    lanes = read_lanes(scenario.net_file)
    message = world_message({"experiment": "e", "participant": "P01", "index": 1}, lanes.values(),
                            scenario.crossings, scenario.path, RiddenVehicle("bicycle", 1.75, 0.6),
                            DisplaySettings(), 1 / 0.017, roadside_seed=7,
                            eye=eye_height(DisplaySettings()))
    return {"message": decode(encode(message)), "lanes": lanes, "scenario": scenario}


def _distance_to_polyline(point: list[float], line: list[list[float]]) -> float:
    best = math.inf
    for (ax, ay), (bx, by) in itertools.pairwise(line):
        dx, dy = bx - ax, by - ay
        u = max(0.0, min(1.0, ((point[0] - ax) * dx + (point[1] - ay) * dy) / (dx * dx + dy * dy)))
        best = min(best, math.dist(point, (ax + u * dx, ay + u * dy)))
    return best


def test_every_lane_is_sumos_shape_with_its_borders_half_a_width_away(world: dict) -> None:
    message, lanes = world["message"], world["lanes"]
    assert message["type"] == "world" and message["version"] == VERSION
    assert {lane["id"] for lane in message["lanes"]} == set(lanes)
    for lane in message["lanes"]:
        shape = lanes[lane["id"]]
        assert lane["width"] == shape.width and lane["edge"] == shape.edge_id
        assert [tuple(p) for p in lane["centreline"]] == list(shape.points)
        for side in ("left", "right"):
            for point in lane[side]:
                assert _distance_to_polyline(point, lane["centreline"]) == pytest.approx(
                    0.5 * shape.width, abs=1e-9)


def test_markings_are_the_replays_lines_and_kerbs_the_outer_edges(world: dict) -> None:
    message, lanes = world["message"], world["lanes"]
    replay = next(e for e in road_scene(lanes.values())["entities"] if e["id"] == "markings")
    replayed = [[[p["x"], p["y"]] for p in line["points"]] for line in replay["lines"]]
    assert [m["points"] for m in message["markings"]] == replayed
    # The street's two outer edges, and not the line between the directions.
    assert len(message["kerbs"]) == 2
    for kerb in message["kerbs"]:
        assert kerb["height"] == KERB_HEIGHT
        touching = [lane for lane in message["lanes"]
                    if any(kerb["points"] == lane[side] for side in ("left", "right"))]
        assert len(touching) == 1


def test_conflict_points_lie_on_the_crossed_lanes_and_the_crossing_covers_them(world: dict) -> None:
    message, scenario = world["message"], world["scenario"]
    crossing = message["crossing"]
    for point, lane in zip(message["conflict_points"], scenario.crossings, strict=True):
        assert point["lane"] == lane.name
        assert _distance_to_polyline(point["point"], [list(p) for p in lane.centreline.points]) \
            == pytest.approx(0.0, abs=1e-6)
        met = intersect_path_with_polyline(scenario.path, lane.centreline.points)
        assert met is not None and met[0] < crossing["length"]
    assert crossing["start"] == [scenario.path.start_x, scenario.path.start_y]


def test_vehicle_types_rider_and_display(world: dict) -> None:
    message = world["message"]
    for name, kind in VEHICLE_TYPES.items():
        drawn = message["vehicle_types"][name]
        assert (drawn["length"], drawn["width"], tuple(drawn["colour"])) == (
            kind.length, kind.width, kind.colour)
    assert message["rider"] == {"vehicle": "bicycle", "length": 1.75, "width": 0.6,
                                "eye_height": HEAD_HEIGHT, "eye_back": 0.875}
    assert message["display"]["rate_hz"] == pytest.approx(1 / 0.017)
    assert message["roadside_seed"] == 7
    assert eye_height(DisplaySettings(eye_height=1.2)) == 1.2


def test_the_camera_puts_a_point_ahead_at_the_centre_and_one_to_the_right_right() -> None:
    from bikesim.display.camera import Camera

    camera = Camera((0.0, 0.0, 1.5), heading=math.pi / 2, lean=0.0, hfov_deg=90.0, width=800,
                    height=400)
    assert camera.project((0.0, 10.0, 1.5)) == pytest.approx((400.0, 200.0))
    # 45° to the right (east, looking north) is the right edge at hfov 90°.
    assert camera.project((10.0, 10.0, 1.5)) == pytest.approx((800.0, 200.0))
    # Up at the vertical half-angle atan(tan 45° / 2) is the top edge.
    assert camera.project((0.0, 10.0, 1.5 + 10.0 * 0.5)) == pytest.approx((400.0, 0.0))
    assert camera.project((0.0, -1.0, 1.5)) is None
    # Leaning right, the camera's up tilts right: a point straight up the old vertical
    # now shows to the left of the centre line.
    leaning = Camera((0.0, 0.0, 1.5), math.pi / 2, 0.2, 90.0, 800, 400)
    projected = leaning.project((0.0, 10.0, 3.0))
    assert projected is not None and projected[0] < 400.0


def test_the_eye_is_the_displays_setting_else_the_rigs_head_height_else_the_figures() -> None:
    assert eye_height(DisplaySettings(eye_height=1.2), rig_head_height=1.5) == 1.2
    assert eye_height(DisplaySettings(), rig_head_height=1.5) == 1.5
    assert eye_height(DisplaySettings()) == HEAD_HEIGHT
