"""The Foxglove 3-D replay: official schemas derived from the SDK, valid messages, right geometry."""

from __future__ import annotations

import importlib
import itertools
import math
from pathlib import Path
from typing import Any

import jsonschema
import libsumo
import orjson
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from mcap.reader import make_reader

from bikesim.foundation import road
from bikesim.foundation.geometry import LaneCentreline, LaneCrossing, sumo_angle_to_heading
from bikesim.foundation.network import LaneShape
from bikesim.foundation.streams import VEHICLE_TYPES, VehicleTypeName
from bikesim.record import foxglove_jsonschema as fj
from bikesim.record import foxglove_scene as fs
from bikesim.record.mcap import TrialWriter, read_trial
from bikesim.traffic.scenario import load_scenario
from bikesim.traffic.sumo import SumoSimulation
from tests.conftest import ROOT

Json = dict[str, Any]


@pytest.fixture(scope="module")
def live() -> dict[str, jsonschema.Draft202012Validator]:
    """Validators of the schemas derived now from the installed foxglove-sdk."""
    validators = {}
    for name in fj.SHIPPED:
        schema = fj.derive(name)
        jsonschema.Draft202012Validator.check_schema(schema)
        validators[name] = jsonschema.Draft202012Validator(schema)
    return validators


def check(validator: jsonschema.Draft202012Validator, message: Json) -> None:
    """Valid as built and as written to the file (encoded and decoded again)."""
    validator.validate(message)
    validator.validate(orjson.loads(orjson.dumps(message)))


def lane(lane_id: str, edge: str, index: int, points: tuple[tuple[float, float], ...],
         width: float) -> LaneShape:
    length = sum(math.dist(a, b) for a, b in itertools.pairwise(points))
    return LaneShape(lane_id, edge, index, points, width, length, 13.89)


# A street as the parametric builder lays it out: two lanes each way, a 2 m median.
DIVIDED = (
    lane("eastbound_0", "eastbound", 0, ((0.0, 1.75), (600.0, 1.75)), 3.5),
    lane("eastbound_1", "eastbound", 1, ((0.0, 5.25), (600.0, 5.25)), 3.5),
    lane("westbound_1", "westbound", 1, ((600.0, 10.75), (0.0, 10.75)), 3.5),
    lane("westbound_0", "westbound", 0, ((600.0, 14.25), (0.0, 14.25)), 3.5),
)
# One lane each way without a median; the eastbound lane bends twice.
OPPOSING = (
    lane("eastbound_0", "eastbound", 0, ((-200.0, -1.53), (0.0, -1.53), (40.0, 8.47), (100.0, 8.47)),
         3.06),
    lane("westbound_0", "westbound", 0, ((200.0, 1.53), (-200.0, 1.53)), 3.06),
)


# --- the schemas ---------------------------------------------------------------------------

@pytest.mark.parametrize("name", fj.SHIPPED)
def test_the_shipped_schemas_are_the_live_derivation_from_the_installed_sdk(name: str) -> None:
    path = fj.SCHEMA_FOLDER / f"{name}.json"
    assert path.read_text(encoding="utf-8") == fj.schema_text(fj.derive(name))
    assert fj.load_shipped(name) == fj.derive(name)


def test_the_channel_specs_carry_the_shipped_schemas_under_their_official_names() -> None:
    tf, scene, static = fs.tf_channel(), fs.scene_channel(), fs.scene_channel(fs.STATIC_SCENE_TOPIC)
    assert (tf.topic, tf.schema_name) == ("/tf", "foxglove.FrameTransforms")
    assert (scene.topic, scene.schema_name) == ("/scene", "foxglove.SceneUpdate")
    assert (static.topic, static.schema_name) == ("/scene/static", "foxglove.SceneUpdate")
    assert tf.schema == fj.load_shipped("foxglove.FrameTransforms")
    assert scene.schema == static.schema == fj.load_shipped("foxglove.SceneUpdate")


def properties(schema: Json, *path: str) -> Json:
    """The schema of the field at ``path``, through arrays."""
    for name in path:
        if schema.get("type") == "array":
            schema = schema["items"]
        schema = schema["properties"][name]
    return schema["items"] if schema.get("type") == "array" else schema


def test_the_derivation_gives_what_foxglove_publishes_for_its_schemas() -> None:
    # Facts of foxglove-sdk's schemas/jsonschema/SceneUpdate.json and FrameTransforms.json.
    scene = fj.derive("foxglove.SceneUpdate")
    entity = properties(scene, "entities")
    assert entity["title"] == "foxglove.SceneEntity"
    assert entity["required"] == ["timestamp", "frame_id", "id", "lifetime", "frame_locked", "metadata",
                                  "arrows", "cubes", "spheres", "cylinders", "lines", "triangles",
                                  "texts", "models"]
    time, duration = entity["properties"]["timestamp"], entity["properties"]["lifetime"]
    assert time == {"type": "object", "title": "time", "properties": {
        "sec": {"type": "integer", "minimum": 0},
        "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999}}}
    assert duration == {"type": "object", "title": "duration", "properties": {
        "sec": {"type": "integer"}, "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999}}}
    assert properties(scene, "entities", "lines", "indices") == {"type": "integer", "minimum": 0}
    assert properties(scene, "entities", "models", "data") == {"type": "string",
                                                               "contentEncoding": "base64"}
    assert properties(scene, "entities", "cubes", "size")["required"] == ["x", "y", "z"]
    assert properties(scene, "entities", "cubes", "color", "a") == {"type": "number"}
    line_type = properties(scene, "entities", "lines", "type")
    assert [(v["title"], v["const"]) for v in line_type["oneOf"]] == [
        ("LINE_STRIP", 0), ("LINE_LOOP", 1), ("LINE_LIST", 2)]
    deletion_type = properties(scene, "deletions", "type")
    assert deletion_type["title"] == "foxglove.SceneEntityDeletionType"
    assert [(v["title"], v["const"]) for v in deletion_type["oneOf"]] == [("MATCHING_ID", 0), ("ALL", 1)]
    assert scene["required"] == ["deletions", "entities"]
    transform = properties(fj.derive("foxglove.FrameTransforms"), "transforms")
    assert transform["required"] == ["timestamp", "parent_frame_id", "child_frame_id", "translation",
                                     "rotation"]
    assert properties(transform, "rotation")["required"] == ["x", "y", "z", "w"]


def test_each_rule_of_the_derivation_on_a_descriptor_made_for_it() -> None:
    descriptor_pb2 = importlib.import_module("google.protobuf.descriptor_pb2")
    field = descriptor_pb2.FieldDescriptorProto
    file = descriptor_pb2.FileDescriptorProto(name="t/Probe.proto", package="t", syntax="proto3")
    message = file.message_type.add(name="Probe")
    enum = message.enum_type.add(name="Mode")
    enum.value.add(name="OFF", number=0)
    enum.value.add(name="ON", number=3)
    fields = [("f64", field.TYPE_DOUBLE), ("f32", field.TYPE_FLOAT), ("i64", field.TYPE_INT64),
              ("s32", field.TYPE_SINT32), ("u64", field.TYPE_UINT64), ("x32", field.TYPE_FIXED32),
              ("flag", field.TYPE_BOOL), ("text", field.TYPE_STRING), ("blob", field.TYPE_BYTES)]
    for number, (name, kind) in enumerate(fields, 1):
        message.field.add(name=name, number=number, type=kind, label=field.LABEL_OPTIONAL)
    message.field.add(name="mode", number=20, type=field.TYPE_ENUM, type_name=".t.Probe.Mode",
                      label=field.LABEL_OPTIONAL)
    message.field.add(name="many", number=21, type=field.TYPE_INT32, label=field.LABEL_REPEATED)
    message.field.add(name="maybe", number=22, type=field.TYPE_STRING, label=field.LABEL_OPTIONAL,
                      proto3_optional=True, oneof_index=0)
    message.oneof_decl.add(name="_maybe")
    data = descriptor_pb2.FileDescriptorSet(file=[file]).SerializeToString()
    schema = fj.derive_from_descriptor("t.Probe", data)
    props = schema["properties"]
    assert schema["title"] == "t.Probe" and schema["type"] == "object"
    assert props["f64"] == props["f32"] == {"type": "number"}
    assert props["i64"] == props["s32"] == {"type": "integer"}
    assert props["u64"] == props["x32"] == {"type": "integer", "minimum": 0}
    assert props["flag"] == {"type": "boolean"} and props["text"] == {"type": "string"}
    assert props["blob"] == {"type": "string", "contentEncoding": "base64"}
    assert props["mode"] == {"title": "t.ProbeMode", "oneOf": [{"title": "OFF", "const": 0},
                                                               {"title": "ON", "const": 3}]}
    assert props["many"] == {"type": "array", "items": {"type": "integer"}}
    assert schema["required"] == [name for name, _ in fields] + ["mode", "many"]  # not "maybe"
    with pytest.raises(ValueError, match="does not describe"):
        fj.derive_from_descriptor("t.Missing", data)


# --- the messages validate -----------------------------------------------------------------

def vehicle_rows() -> list[tuple[str, str, str, float, float, float, float, float, float, float,
                                  bool]]:
    rows = []
    for i, (name, kind) in enumerate([*VEHICLE_TYPES.items(), ("tram", None)]):
        length, width = (kind.length, kind.width) if kind is not None else (30.0, 2.65)
        rows.append((f"{name}.{i}", name, "near_1", 10.0 * i, 1.75, 37.5 * i, 13.9, 10.0 * i, length,
                     width, i % 2 == 0))
    return rows


def test_every_message_validates_against_the_official_schemas(
        live: dict[str, jsonschema.Draft202012Validator], tmp_path: Path) -> None:
    scene, transforms = live["foxglove.SceneUpdate"], live["foxglove.FrameTransforms"]
    scenario = load_scenario(ROOT / "traffic" / "four-lane-divided", cache_dir=tmp_path)
    check(scene, fs.road_scene(scenario.crossings))
    check(scene, fs.road_scene(DIVIDED))
    check(scene, fs.road_scene(OPPOSING))
    check(scene, fs.vehicle_scene(12_345_678_901, vehicle_rows(), 0.025))
    check(scene, fs.vehicle_scene(0, [], 0.025))
    check(scene, fs.bike_scene(1.75, 0.6))
    check(scene, fs.bike_scene(0.9, 0.45))
    check(transforms, fs.bike_transforms(999_999_999, 200.0, -0.3, math.pi / 2, -0.2, 1.75))


def test_a_message_that_breaks_the_schema_is_refused(live: dict[str, jsonschema.Draft202012Validator],
                                                     ) -> None:
    # The schemas have teeth: a missing field, a fractional or too large nsec and an
    # unknown enum value fail.
    good = fs.vehicle_scene(10_000_000, vehicle_rows()[:1], 0.025)
    entity = dict(good["entities"][0])
    for broken in ({k: v for k, v in entity.items() if k != "models"},
                   {**entity, "timestamp": {"sec": 0, "nsec": 0.5}},
                   {**entity, "timestamp": {"sec": 0, "nsec": 1_000_000_000}}):
        with pytest.raises(jsonschema.ValidationError):
            live["foxglove.SceneUpdate"].validate({"deletions": [], "entities": [broken]})
    line = fs.road_scene(DIVIDED)["entities"][-1]["lines"][0]
    with pytest.raises(jsonschema.ValidationError):
        live["foxglove.SceneUpdate"].validate({"deletions": [], "entities": [
            {**entity, "lines": [{**line, "type": 7}]}]})


def test_stamps_and_lifetimes_are_whole_nanoseconds() -> None:
    message = fs.vehicle_scene(12_345_678_901, vehicle_rows()[:1], 0.025)
    assert message["entities"][0]["timestamp"] == {"sec": 12, "nsec": 345_678_901}
    assert message["entities"][0]["lifetime"] == {"sec": 0, "nsec": 25_000_000}
    transform = fs.bike_transforms(3_000_000_007, 0.0, 0.0, 0.0, 0.0, 1.75)["transforms"][0]
    assert transform["timestamp"] == {"sec": 3, "nsec": 7}
    with pytest.raises(ValueError, match="positive"):
        fs.vehicle_scene(0, [], 0.0)


finite = st.floats(-1e6, 1e6, allow_nan=False, allow_infinity=False)


@settings(max_examples=200, deadline=None)
@given(moves=st.lists(st.lists(st.tuples(finite, finite, st.sampled_from([0.0, 90.0, 237.5, 359.9])),
                               min_size=0, max_size=4), min_size=1, max_size=4),
       stamp_ns=st.integers(0, 10**12))
def test_the_fast_scene_encoding_decodes_to_exactly_the_scene_message(
        moves: list[list[tuple[float, float, float]]], stamp_ns: int) -> None:
    """Message after message, with vehicles coming, going and turning, the encoder's bytes
    read back as :func:`vehicle_scene`'s message, float for float."""
    encoder = fs.VehicleSceneEncoder(0.025)
    kinds = vehicle_rows()
    for step, positions in enumerate(moves):
        rows = [(kind[0], kind[1], kind[2], x, y, angle, *kind[6:])
                for kind, (x, y, angle) in zip(kinds, positions, strict=False)]
        expected = orjson.loads(orjson.dumps(fs.vehicle_scene(stamp_ns + step, rows, 0.025)))
        assert orjson.loads(encoder.encode(stamp_ns + step, rows)) == expected


# --- geometry ------------------------------------------------------------------------------

def rotate(q: Json, v: tuple[float, float, float]) -> tuple[float, float, float]:
    """``v`` rotated by the unit quaternion ``q`` (rotation matrix of q)."""
    x, y, z, w = q["x"], q["y"], q["z"], q["w"]
    assert math.isclose(x * x + y * y + z * z + w * w, 1.0, abs_tol=1e-12)
    m = ((1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)),
         (2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)),
         (2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)))
    rx, ry, rz = (sum(m[i][j] * v[j] for j in range(3)) for i in range(3))
    return rx, ry, rz


@pytest.mark.parametrize("angle", [0.0, 90.0, 180.0, 237.5, 359.0])
def test_a_vehicle_cube_stands_half_its_length_behind_the_front_bumper(angle: float) -> None:
    row = ("car.7", "car", "near_1", 104.2, -3.3, angle, 13.9, 55.0, 5.0, 1.8, True)
    entity = fs.vehicle_scene(0, [row], 0.025)["entities"][0]
    assert entity["id"] == "car.7" and entity["frame_id"] == "world"
    cube = entity["cubes"][0]
    heading = sumo_angle_to_heading(angle)
    centre = cube["pose"]["position"]
    assert centre["x"] == pytest.approx(104.2 - 2.5 * math.cos(heading), abs=1e-12)
    assert centre["y"] == pytest.approx(-3.3 - 2.5 * math.sin(heading), abs=1e-12)
    assert cube["size"] == {"x": 5.0, "y": 1.8, "z": fs.VEHICLE_HEIGHTS["car"]}
    assert centre["z"] == pytest.approx(0.5 * fs.VEHICLE_HEIGHTS["car"])  # on the road
    # The cube's length (its x) points along the heading, so its front face is the bumper.
    forward = rotate(cube["pose"]["orientation"], (1.0, 0.0, 0.0))
    assert forward == pytest.approx((math.cos(heading), math.sin(heading), 0.0), abs=1e-12)
    front = (centre["x"] + 2.5 * forward[0], centre["y"] + 2.5 * forward[1])
    assert front == pytest.approx((104.2, -3.3), abs=1e-12)


def test_vehicles_are_coloured_and_sized_by_their_type() -> None:
    entities = fs.vehicle_scene(0, vehicle_rows(), 0.025)["entities"]
    for entity, row in zip(entities, vehicle_rows(), strict=True):
        cube = entity["cubes"][0]
        assert (cube["size"]["x"], cube["size"]["y"]) == (row[8], row[9])
        kind = VEHICLE_TYPES.get(row[1])  # type: ignore[call-overload]
        if kind is None:
            assert cube["color"] == dict(zip("rgba", fs.DEFAULT_VEHICLE_COLOUR, strict=True))
            assert cube["size"]["z"] == fs.DEFAULT_VEHICLE_HEIGHT
        else:
            assert cube["color"] == {"r": kind.colour[0] / 255, "g": kind.colour[1] / 255,
                                     "b": kind.colour[2] / 255, "a": 1.0}
            assert cube["size"]["z"] == fs.VEHICLE_HEIGHTS[row[1]]
        assert {"key": "lane", "value": "near_1"} in entity["metadata"]


def test_vehicle_heights_are_sumos_defaults_for_the_vehicle_classes(tmp_path: Path) -> None:
    classes: dict[VehicleTypeName, str] = {"car": "passenger", "van": "delivery", "truck": "truck",
                                           "bus": "bus", "motorcycle": "motorcycle"}
    assert set(classes) == set(VEHICLE_TYPES) == set(fs.VEHICLE_HEIGHTS)
    routes = tmp_path / "types.rou.xml"
    routes.write_text("<routes>" + "".join(f'<vType id="{c}" vClass="{c}"/>' for c in classes.values())
                      + "</routes>", encoding="utf-8")
    scenario = load_scenario(ROOT / "traffic" / "one-lane", cache_dir=tmp_path)
    with SumoSimulation(scenario.net_file, 10_000_000, 1, ["--route-files", str(routes)]):
        for name, vehicle_class in classes.items():
            assert libsumo.vehicletype.getHeight(vehicle_class) == fs.VEHICLE_HEIGHTS[name]
            assert libsumo.vehicletype.getLength(vehicle_class) == VEHICLE_TYPES[name].length


def head_of(scene: Json) -> tuple[float, float, float]:
    rider = next(e for e in scene["entities"] if e["id"] == "rider")
    (head,) = rider["spheres"]
    position = head["pose"]["position"]
    return position["x"], position["y"], position["z"]


def to_world(transforms: Json, point: tuple[float, float, float]) -> tuple[float, float, float]:
    (transform,) = transforms["transforms"]
    assert (transform["parent_frame_id"], transform["child_frame_id"]) == ("world", "bicycle")
    rotated = rotate(transform["rotation"], point)
    t = transform["translation"]
    return rotated[0] + t["x"], rotated[1] + t["y"], rotated[2] + t["z"]


@pytest.mark.parametrize("heading", [0.0, math.pi / 2, 2.3, -1.0])
@pytest.mark.parametrize("lean", [0.25, -0.25, 0.6])
def test_positive_lean_moves_the_riders_head_to_the_right(heading: float, lean: float) -> None:
    scene = fs.bike_scene(1.75, 0.6)
    head = head_of(scene)
    assert head[1] == 0.0 and head[2] == pytest.approx(fs.HEAD_HEIGHT)
    upright = to_world(fs.bike_transforms(0, 10.0, 20.0, heading, 0.0, 1.75), head)
    leaning = to_world(fs.bike_transforms(0, 10.0, 20.0, heading, lean, 1.75), head)
    right = (math.sin(heading), -math.cos(heading))  # the rider's right, in the plane
    forward = (math.cos(heading), math.sin(heading))
    dx, dy = leaning[0] - upright[0], leaning[1] - upright[1]
    # The bicycle rolls about its line of contacts, on the ground: the head swings sideways.
    assert dx * right[0] + dy * right[1] == pytest.approx(head[2] * math.sin(lean), abs=1e-12)
    assert dx * forward[0] + dy * forward[1] == pytest.approx(0.0, abs=1e-12)
    assert leaning[2] == pytest.approx(head[2] * math.cos(lean), abs=1e-12)


def test_the_bicycle_frame_sits_at_the_footprint_centre_and_faces_the_heading() -> None:
    heading = 1.1
    transforms = fs.bike_transforms(0, 10.0, 20.0, heading, 0.3, 1.75)
    origin = to_world(transforms, (0.0, 0.0, 0.0))
    assert origin == pytest.approx((10.0 - 0.875 * math.cos(heading), 20.0 - 0.875 * math.sin(heading),
                                    0.0), abs=1e-12)
    # The front of the footprint, on the ground, stays on the ground whatever the lean.
    assert to_world(transforms, (0.875, 0.0, 0.0)) == pytest.approx((10.0, 20.0, 0.0), abs=1e-12)


def test_the_bicycles_wheels_fill_its_footprint_and_touch_the_ground() -> None:
    for length in (1.75, 1.2):
        bicycle = next(e for e in fs.bike_scene(length, 0.6)["entities"] if e["id"] == "bicycle")
        assert bicycle["frame_id"] == "bicycle" and bicycle["frame_locked"] is True
        rear, front = bicycle["cylinders"]
        for wheel in (rear, front):
            diameter = wheel["size"]["x"]
            assert wheel["pose"]["position"]["z"] == pytest.approx(0.5 * diameter)  # on the ground
            axis = rotate(wheel["pose"]["orientation"], (0.0, 0.0, 1.0))  # a cylinder's axis is z
            assert abs(axis[1]) == pytest.approx(1.0)  # the axle runs across the bicycle
        assert rear["pose"]["position"]["x"] - 0.5 * rear["size"]["x"] == pytest.approx(-0.5 * length)
        assert front["pose"]["position"]["x"] + 0.5 * front["size"]["x"] == pytest.approx(0.5 * length)


def inside_triangle(p: tuple[float, float], a: Json, b: Json, c: Json) -> bool:
    def side(u: Json, v: Json) -> float:
        return float((v["x"] - u["x"]) * (p[1] - u["y"]) - (v["y"] - u["y"]) * (p[0] - u["x"]))
    d1, d2, d3 = side(a, b), side(b, c), side(c, a)
    return (d1 >= -1e-9 and d2 >= -1e-9 and d3 >= -1e-9) or (d1 <= 1e-9 and d2 <= 1e-9 and d3 <= 1e-9)


def covered(surface: Json, p: tuple[float, float]) -> bool:
    points, indices = surface["points"], surface["indices"]
    return any(inside_triangle(p, points[indices[k]], points[indices[k + 1]], points[indices[k + 2]])
               for k in range(0, len(indices), 3))


def samples(shape: tuple[tuple[float, float], ...], step: float, keep_off: float,
            ) -> list[tuple[float, float, float, float]]:
    """(x, y, left normal x, y) along a polyline, ``keep_off`` [m] away from its vertices."""
    out = []
    for (ax, ay), (bx, by) in itertools.pairwise(shape):
        length = math.dist((ax, ay), (bx, by))
        ux, uy = (bx - ax) / length, (by - ay) / length
        s = keep_off
        while s <= length - keep_off:
            out.append((ax + s * ux, ay + s * uy, -uy, ux))
            s += step
    return out


@pytest.mark.parametrize("lanes", [DIVIDED, OPPOSING], ids=["divided", "opposing-with-bends"])
def test_each_lane_surface_covers_its_centreline_to_half_its_width(lanes: tuple[LaneShape, ...]) -> None:
    entities = {e["id"]: e for e in fs.road_scene(lanes)["entities"]}
    for shape in lanes:
        (surface,) = entities[f"lane/{shape.lane_id}"]["triangles"]
        assert all(point["z"] == 0.0 for point in surface["points"])
        half = 0.5 * shape.width
        for x, y, nx, ny in samples(shape.points, 2.5, 0.0):
            for offset in (-half + 1e-3, -0.5 * half, 0.0, 0.5 * half, half - 1e-3):
                assert covered(surface, (x + offset * nx, y + offset * ny)), (shape.lane_id, x, y, offset)
        # ... and no further (away from bends, where the mitred corners reach out).
        for x, y, nx, ny in samples(shape.points, 2.5, 2.0 * shape.width):
            for offset in (-half - 0.01, half + 0.01):
                assert not covered(surface, (x + offset * nx, y + offset * ny)), (shape.lane_id, x, y)


def test_the_surfaces_face_up() -> None:
    for entity in fs.road_scene(OPPOSING)["entities"][:2]:
        (surface,) = entity["triangles"]
        points, indices = surface["points"], surface["indices"]
        for k in range(0, len(indices), 3):
            a, b, c = (points[i] for i in indices[k:k + 3])
            cross = (b["x"] - a["x"]) * (c["y"] - a["y"]) - (b["y"] - a["y"]) * (c["x"] - a["x"])
            assert cross > 0  # counter-clockwise seen from above: the normal points up


def marking_lines(lanes: Any) -> tuple[list[float], list[list[tuple[float, float]]]]:
    """y of each solid line (all these streets run along x) and the dashes' end points."""
    (markings,) = [e for e in fs.road_scene(lanes)["entities"] if e["id"] == "markings"]
    solid, dashed = [], []
    for line in markings["lines"]:
        assert line["thickness"] == road.MARKING_WIDTH and line["pose"]["position"]["z"] > 0
        points = [(p["x"], p["y"]) for p in line["points"]]
        if line["type"] == 0:
            ys = {round(y, 9) for _, y in points}
            assert len(ys) == 1
            solid.append(ys.pop())
        else:
            assert line["type"] == 2
            dashed.append(points)
    return sorted(solid), dashed


def test_edge_lines_are_solid_and_lane_separators_dashed() -> None:
    solid, dashed = marking_lines(DIVIDED)
    assert solid == [0.0, 7.0, 9.0, 16.0]  # the kerbs and the median's edges
    assert len(dashed) == 2  # one separator each way
    for points in dashed:
        (y,) = {round(y, 9) for _, y in points}
        assert y in (3.5, 12.5)
        # Dashes run from the lane's start: x = 0 eastbound (y = 3.5), x = 600 westbound.
        along = [x if y == 3.5 else 600.0 - x for x, _ in points]
        starts, ends = along[0::2], along[1::2]
        assert starts[0] == pytest.approx(0.0)
        assert all(e - s == pytest.approx(road.DASH_LENGTH) for s, e in zip(starts, ends, strict=True))
        assert all(s2 - e1 == pytest.approx(road.DASH_GAP) for e1, s2 in zip(ends, starts[1:], strict=False))
        assert len(starts) == math.ceil(600.0 / (road.DASH_LENGTH + road.DASH_GAP))


def test_the_line_between_opposing_lanes_is_solid_and_drawn_once() -> None:
    straight = (lane("eastbound_0", "eastbound", 0, ((-200.0, -1.53), (200.0, -1.53)), 3.06),
                OPPOSING[1])
    solid, dashed = marking_lines(straight)
    assert solid == [-3.06, 0.0, 3.06] and dashed == []


def test_crossings_and_network_lanes_draw_the_same_road() -> None:
    crossings = [LaneCrossing(name=shape.lane_id, sumo_lane=shape.lane_id, sumo_edge=shape.edge_id,
                              sumo_lane_index=shape.index, index=k, conflict_x=0.0, conflict_y=0.0,
                              conflict_lane_pos=0.0, near_edge=0.0, conflict=0.0, far_edge=0.0,
                              width=shape.width, crossing_sine=1.0,
                              centreline=LaneCentreline(shape.points, shape.length))
                 for k, shape in enumerate(DIVIDED)]
    assert fs.road_scene(crossings) == fs.road_scene(DIVIDED)


# --- a trial file --------------------------------------------------------------------------

def test_the_replay_round_trips_through_a_trial_file(live: dict[str, jsonschema.Draft202012Validator],
                                                     tmp_path: Path) -> None:
    path = tmp_path / "trial-001.mcap"
    written: dict[str, list[tuple[int, Json]]] = {"/tf": [], "/scene": [], "/scene/static": []}
    with TrialWriter(path) as writer:
        channels = {"/tf": writer.add_channel(fs.tf_channel()),
                    "/scene": writer.add_channel(fs.scene_channel()),
                    "/scene/static": writer.add_channel(fs.scene_channel(fs.STATIC_SCENE_TOPIC))}

        def write(topic: str, stamp: int, message: Json) -> None:
            writer.write(channels[topic], stamp, message)
            written[topic].append((stamp, orjson.loads(orjson.dumps(message))))

        write("/scene/static", 0, fs.road_scene(DIVIDED))
        write("/scene/static", 0, fs.bike_scene(1.75, 0.6))
        rows = vehicle_rows()
        for k in range(5):
            stamp = k * 10_000_000
            write("/tf", stamp, fs.bike_transforms(stamp, 300.0, -0.3 + 0.04 * k, math.pi / 2,
                                                   0.01 * k, 1.75))
            moved = [(*row[:3], row[3] + 0.139 * k, *row[4:]) for row in rows]
            write("/scene", stamp, fs.vehicle_scene(stamp, moved, 0.025))
        writer.finish()
    trial = read_trial(path)
    for topic, messages in written.items():
        assert trial.topic(topic) == messages
    with open(path, "rb") as stream:
        summary = make_reader(stream, validate_crcs=True).get_summary()
    assert summary is not None
    names = {summary.channels[c].topic: summary.schemas[summary.channels[c].schema_id]
             for c in summary.channels}
    assert names["/tf"].name == "foxglove.FrameTransforms"
    assert names["/scene"].name == names["/scene/static"].name == "foxglove.SceneUpdate"
    for topic, schema in names.items():
        assert schema.encoding == "jsonschema"
        in_file = jsonschema.Draft202012Validator(orjson.loads(schema.data))
        for _stamp, message in trial.topic(topic):
            in_file.validate(message)
            live[schema.name].validate(message)
