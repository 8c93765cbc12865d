"""Foxglove 3-D replay of a trial: the road, the traffic and the leaning bicycle.

Pure functions that build the JSON messages of Foxglove's well-known schemas
``foxglove.SceneUpdate`` and ``foxglove.FrameTransforms`` (DESIGN.md, MCAP
contract: ``/tf`` and ``/scene``); they do no I/O. Two frames:

- ``world``: SUMO's network coordinates [m], x east, y north, z up, with the
  road surface at z = 0.
- ``bicycle``: origin at the centre of the bicycle's footprint on the ground,
  x forward, y left, z up; it yaws with the heading and rolls with the lean.
  On a straight, unsteered bicycle that origin lies on the line through both
  tyre contacts, the axis a bicycle leans about.

:func:`road_scene` and :func:`bike_scene` are published once; :func:`vehicle_scene`
and :func:`bike_transforms` at the logging rate, so they reuse precomputed
templates: the messages they return share their constant parts (colours,
metadata, empty primitive lists) with one another. Encode them (orjson) and do
not modify them.

Units: SI (m, rad, s); stamps in integer ns since the trial started.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from functools import cache, lru_cache
from typing import Any, Final

import orjson

from bikesim.foundation.geometry import LaneCrossing
from bikesim.foundation.network import LaneShape
from bikesim.foundation.road import MARKING_WIDTH, Point2, RoadLane, road_lane, road_lines
from bikesim.foundation.streams import VEHICLE_TYPES
from bikesim.record.channels import ChannelSpec
from bikesim.record.foxglove_jsonschema import load_shipped

WORLD_FRAME: Final = "world"
BICYCLE_FRAME: Final = "bicycle"

TF_TOPIC: Final = "/tf"
SCENE_TOPIC: Final = "/scene"
STATIC_SCENE_TOPIC: Final = "/scene/static"
"""The road and the bicycle's body, published once at t = 0, on their own topic: a player
that seeks, or that keeps only the latest message per topic and render frame, then still
has them beside the 100 Hz traffic on :data:`SCENE_TOPIC`."""

_NS_PER_S: Final = 1_000_000_000

Json = dict[str, Any]


@cache
def _spec(topic: str, schema_name: str) -> ChannelSpec:
    return ChannelSpec(topic, schema_name, load_shipped(schema_name))


def tf_channel() -> ChannelSpec:
    """``/tf``: ``foxglove.FrameTransforms`` with the shipped official JSON Schema."""
    return _spec(TF_TOPIC, "foxglove.FrameTransforms")


def scene_channel(topic: str = SCENE_TOPIC) -> ChannelSpec:
    """A ``foxglove.SceneUpdate`` channel (``/scene`` by default) with the shipped official
    JSON Schema; use :data:`STATIC_SCENE_TOPIC` for the road and the bicycle's body."""
    return _spec(topic, "foxglove.SceneUpdate")


# --- small JSON builders -------------------------------------------------------------------

def _rgba(r: float, g: float, b: float, a: float = 1.0) -> Json:
    """A Foxglove colour; components in 0…1."""
    return {"r": r, "g": g, "b": b, "a": a}


def _point(x: float, y: float, z: float) -> Json:
    return {"x": x, "y": y, "z": z}


def _pose(x: float = 0.0, y: float = 0.0, z: float = 0.0,
          quaternion: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)) -> Json:
    qx, qy, qz, qw = quaternion
    return {"position": _point(x, y, z), "orientation": {"x": qx, "y": qy, "z": qz, "w": qw}}


def time_of(stamp_ns: int) -> Json:
    """A Foxglove ``time`` {sec, nsec} of an integer stamp [ns] ≥ 0."""
    sec, nsec = divmod(stamp_ns, _NS_PER_S)
    return {"sec": sec, "nsec": nsec}


def duration_of(seconds: float) -> Json:
    """A Foxglove ``duration`` {sec, nsec} of ``seconds`` [s], to the nanosecond."""
    sec, nsec = divmod(round(seconds * _NS_PER_S), _NS_PER_S)
    return {"sec": sec, "nsec": nsec}


_FOREVER: Final = {"sec": 0, "nsec": 0}  # a lifetime of zero: until replaced or deleted
_START: Final = {"sec": 0, "nsec": 0}


def _entity(frame_id: str, entity_id: str, *, timestamp: Json = _START, lifetime: Json = _FOREVER,
            frame_locked: bool = False, metadata: Sequence[tuple[str, str]] = (),
            cubes: list[Json] | None = None, spheres: list[Json] | None = None,
            cylinders: list[Json] | None = None, lines: list[Json] | None = None,
            triangles: list[Json] | None = None) -> Json:
    """A ``foxglove.SceneEntity`` with every field the schema requires."""
    return {
        "timestamp": timestamp, "frame_id": frame_id, "id": entity_id, "lifetime": lifetime,
        "frame_locked": frame_locked,
        "metadata": [{"key": key, "value": value} for key, value in metadata],
        "arrows": [], "cubes": cubes or [], "spheres": spheres or [],
        "cylinders": cylinders or [], "lines": lines or [], "triangles": triangles or [],
        "texts": [], "models": [],
    }


def _scene(entities: list[Json]) -> Json:
    return {"deletions": [], "entities": entities}


# --- the road ------------------------------------------------------------------------------

ROAD_COLOUR: Final = (0.30, 0.30, 0.32, 1.0)
"""Asphalt grey (RGBA, 0…1)."""
MARKING_COLOUR: Final = (0.95, 0.95, 0.95, 1.0)
"""White road markings (RGBA, 0…1)."""
MARKING_HEIGHT: Final = 0.01
"""m above the road surface, so that the markings never fight it for depth."""


def _surface(lane: RoadLane) -> Json:
    """The lane as a triangle strip between its borders (counter-clockwise seen from above)."""
    left, right = lane.border(1), lane.border(-1)
    points = []
    for (lx, ly), (rx, ry) in zip(left, right, strict=True):
        points.append(_point(lx, ly, 0.0))
        points.append(_point(rx, ry, 0.0))
    indices: list[int] = []
    for i in range(len(lane.points) - 1):
        l0, r0, l1, r1 = 2 * i, 2 * i + 1, 2 * i + 2, 2 * i + 3
        indices.extend((l0, r0, r1, l0, r1, l1))
    return {"pose": _pose(), "points": points, "color": _rgba(*ROAD_COLOUR), "colors": [],
            "indices": indices}


def _line(points: Sequence[Point2], line_type: int) -> Json:
    return {"type": line_type, "pose": _pose(z=MARKING_HEIGHT), "thickness": MARKING_WIDTH,
            "scale_invariant": False, "points": [_point(x, y, 0.0) for x, y in points],
            "color": _rgba(*MARKING_COLOUR), "colors": [], "indices": []}


_LINE_STRIP, _LINE_LIST = 0, 2


def road_scene(lanes: Iterable[LaneCrossing | LaneShape]) -> Json:
    """The road as a ``foxglove.SceneUpdate`` in frame ``world`` (stamp 0, lifetime 0 = forever).

    ``lanes``: the scenario's crossings (:attr:`Scenario.crossings`) or every lane of the
    network (:func:`bikesim.foundation.network.read_lanes`). Each lane is an entity
    ``lane/<name>`` whose triangles cover its SUMO centreline shape to half its width on
    either side, at z = 0. One entity ``markings`` draws white lines
    (:data:`MARKING_WIDTH` wide, :data:`MARKING_HEIGHT` above the road) on the lane
    borders: a border between two lanes of one edge (one direction) is dashed
    (:data:`DASH_LENGTH` line, :data:`DASH_GAP` gap); every other border, the road's
    edges and the line between opposing directions, is solid, and drawn once where two
    lanes share it (both shapes with the same vertices, as on the parametric streets).
    """
    outlines = [road_lane(lane) for lane in lanes]
    entities = []
    for lane in outlines:
        entities.append(_entity(WORLD_FRAME, f"lane/{lane.name}", triangles=[_surface(lane)],
                                metadata=(("sumo_lane", lane.sumo_lane),
                                          ("width_m", f"{lane.width:g}"))))
    lines = [_line(list(line.points), _LINE_STRIP if line.style == "solid" else _LINE_LIST)
             for line in road_lines(outlines)]
    if lines:
        entities.append(_entity(WORLD_FRAME, "markings", lines=lines))
    return _scene(entities)


# --- the traffic ---------------------------------------------------------------------------

VEHICLE_HEIGHTS: Final[dict[str, float]] = {
    "car": 1.5, "van": 2.86, "truck": 2.4, "bus": 3.4, "motorcycle": 1.5,
}
"""Drawn height [m] of each vehicle type: SUMO 1.28's defaults for the vehicle classes
passenger, delivery, truck, bus and motorcycle (SUMO documentation, "Vehicle Type
Parameter Defaults"), the classes :data:`bikesim.foundation.streams.VEHICLE_TYPES` takes its
sizes from."""
DEFAULT_VEHICLE_HEIGHT: Final = 1.5
"""m; SUMO's default vehicle height, for a type bikesim does not know."""
DEFAULT_VEHICLE_COLOUR: Final = (0.6, 0.6, 0.6, 1.0)


_Look = tuple[Json, float, Json, list[Json]]


def _vehicle_look(vehicle_type: str, lane: str, length: float, width: float) -> _Look:
    """(colour, half height [m], size, metadata) of a vehicle: what its entity shares with
    every vehicle of its type, lane and size."""
    known = VEHICLE_TYPES.get(vehicle_type)  # type: ignore[call-overload]
    if known is None:
        colour, height = _rgba(*DEFAULT_VEHICLE_COLOUR), DEFAULT_VEHICLE_HEIGHT
    else:
        r, g, b = known.colour
        colour, height = _rgba(r / 255, g / 255, b / 255), VEHICLE_HEIGHTS[vehicle_type]
    return (colour, 0.5 * height, _point(length, width, height),
            [{"key": "type", "value": vehicle_type}, {"key": "lane", "value": lane}])


def _heading_of(angle: float) -> tuple[float, float, float, float]:
    """(cos, sin) of the heading of a SUMO angle [deg] and the z, w of its yaw quaternion."""
    heading = math.radians(90.0 - angle)  # sumo_angle_to_heading
    return math.cos(heading), math.sin(heading), math.sin(0.5 * heading), math.cos(0.5 * heading)


# Memos: a trial has a few vehicle types, lanes and sizes, and its vehicles drive along a
# few lane segments, each at one SUMO angle.
_LOOKS: dict[tuple[str, str, float, float], _Look] = {}
_HEADINGS: dict[float, tuple[float, float, float, float]] = {}
_EMPTY: Final[list[Json]] = []  # shared by every vehicle entity; never appended to


def vehicle_scene(stamp_ns: int, rows: Iterable[Sequence[Any]], lifetime_s: float) -> Json:
    """The traffic at ``stamp_ns`` [ns] as a ``foxglove.SceneUpdate`` in frame ``world``.

    ``rows``: :attr:`bikesim.traffic.component.TrafficFrame.vehicles` (fields in
    ``VEHICLE_FIELDS`` order: id, type, lane, front-bumper x and y [m], SUMO angle [deg,
    0 = north, clockwise], speed, lane position, length, width [m], read from SUMO). Each vehicle is one
    entity, its id the vehicle's, holding one cube ``length`` × ``width`` ×
    :data:`VEHICLE_HEIGHTS` [m] standing on the road, its centre half a length behind the
    front bumper along the heading, coloured as ``VEHICLE_TYPES`` says (grey, 1.5 m high,
    for a type it does not list). ``lifetime_s`` [s, > 0] is how long Foxglove keeps it
    without a newer message: a little more than the publishing period, so that a vehicle
    no longer logged disappears.
    """
    if not lifetime_s > 0:
        raise ValueError(f"a vehicle's lifetime must be positive (0 keeps it forever), got {lifetime_s}")
    timestamp = time_of(stamp_ns)
    lifetime = duration_of(lifetime_s)
    looks, headings = _LOOKS, _HEADINGS
    entities: list[Json] = []
    append = entities.append
    for vehicle_id, vehicle_type, lane, x, y, angle, _speed, _pos, length, width, _read in rows:
        key = (vehicle_type, lane, length, width)
        look = looks.get(key)
        if look is None:
            look = looks[key] = _vehicle_look(vehicle_type, lane, length, width)
        colour, half_height, size, metadata = look
        heading = headings.get(angle)
        if heading is None:
            heading = headings[angle] = _heading_of(angle)
        cos_h, sin_h, qz, qw = heading
        half_length = 0.5 * length
        append({
            "timestamp": timestamp, "frame_id": WORLD_FRAME, "id": vehicle_id, "lifetime": lifetime,
            "frame_locked": False, "metadata": metadata, "arrows": _EMPTY,
            "cubes": [{
                "pose": {"position": {"x": x - half_length * cos_h, "y": y - half_length * sin_h,
                                      "z": half_height},
                         "orientation": {"x": 0.0, "y": 0.0, "z": qz, "w": qw}},
                "size": size,
                "color": colour,
            }],
            "spheres": _EMPTY, "cylinders": _EMPTY, "lines": _EMPTY, "triangles": _EMPTY,
            "texts": _EMPTY, "models": _EMPTY,
        })
    return {"deletions": _EMPTY, "entities": entities}


class VehicleSceneEncoder:
    """:func:`vehicle_scene` encoded straight to JSON bytes, for the logging loop.

    A vehicle's entity differs from one message to the next only in its position (and
    the message's stamp), so each vehicle's constant JSON is built once, by orjson from
    :func:`vehicle_scene`'s own entity, and per message orjson writes only the
    coordinates, all in one call. The bytes decode to exactly :func:`vehicle_scene`'s
    message. One encoder serves one trial, in which an id names one vehicle.
    """

    __slots__ = ("_lifetime_json", "_lifetime_s", "_vehicles")

    def __init__(self, lifetime_s: float) -> None:
        vehicle_scene(0, (), lifetime_s)  # the same check of the lifetime
        self._lifetime_s = lifetime_s
        # (id, SUMO angle) -> (JSON up to the cube's x, the cube centre's offsets from
        # the front bumper [m])
        self._vehicles: dict[tuple[str, float], tuple[bytes, float, float]] = {}
        # What follows an entity's stamp: its lifetime, the same in every message, the
        # entity's end and the comma before the next entity.
        self._lifetime_json = b',"lifetime":' + orjson.dumps(duration_of(lifetime_s)) + b"},"

    def encode(self, stamp_ns: int, rows: Iterable[Sequence[Any]]) -> bytes:
        """The traffic at ``stamp_ns`` [ns]: ``rows`` as :func:`vehicle_scene` takes them."""
        vehicles = self._vehicles
        heads = []
        coordinates: list[float] = []
        for vehicle_id, vehicle_type, lane, x, y, angle, _speed, _pos, length, width, _read in rows:
            template = vehicles.get((vehicle_id, angle))
            if template is None:
                template = vehicles[vehicle_id, angle] = _vehicle_template(
                    vehicle_id, vehicle_type, lane, angle, length, width, self._lifetime_s)
            head, back_x, back_y = template
            heads.append(head)
            coordinates += (x - back_x, y - back_y)
        if not heads:
            return _NO_VEHICLES
        # time_of(stamp_ns) as orjson writes it; the cube, then the entity, closes after it.
        sec, nsec = divmod(stamp_ns, _NS_PER_S)
        ending = b'}}}],"timestamp":{"sec":%d,"nsec":%d}' % (sec, nsec) + self._lifetime_json
        numbers = orjson.dumps(coordinates)[1:-1].split(b",")
        # Each vehicle is head, x, ',"y":', y, ending; one join writes them all, and the
        # last entity's comma becomes the end of the list and of the message.
        parts: list[bytes] = [b"", b"", _Y_KEY, b"", ending] * len(heads)
        parts[0::5] = heads
        parts[1::5] = numbers[0::2]
        parts[3::5] = numbers[1::2]
        return _ENTITIES_KEY + b"".join(parts)[:-1] + b"]}"


_Y_KEY: Final = b',"y":'
_ENTITIES_KEY: Final = b'{"deletions":[],"entities":['


@lru_cache(maxsize=4096)  # a batch meets the same vehicles trial after trial
def _vehicle_template(vehicle_id: str, vehicle_type: str, lane: str, angle: float, length: float,
                      width: float, lifetime_s: float) -> tuple[bytes, float, float]:
    """A vehicle's constant JSON for :class:`VehicleSceneEncoder`, up to its cube's x, and
    the offsets [m] of the cube's centre from the front bumper."""
    row = (vehicle_id, vehicle_type, lane, 0.0, 0.0, angle, 0.0, 0.0, length, width, True)
    entity = vehicle_scene(0, [row], lifetime_s)["entities"][0]
    cube = entity["cubes"][0]
    # The entity without its stamp, lifetime and cube position, which each message
    # supplies; the cube list comes last, so that the position closes it.
    constant = {key: value for key, value in entity.items()
                if key not in ("timestamp", "lifetime", "cubes")}
    cube_head = orjson.dumps({"size": cube["size"], "color": cube["color"],
                              "pose": {"orientation": cube["pose"]["orientation"]}})
    height = orjson.dumps(cube["pose"]["position"]["z"])
    head = (orjson.dumps(constant)[:-1] + b',"cubes":[' + cube_head[:-2]
            + b',"position":{"z":' + height + b',"x":')
    cos_h, sin_h, _qz, _qw = _heading_of(angle)
    half_length = 0.5 * length
    return head, half_length * cos_h, half_length * sin_h


_NO_VEHICLES: Final = orjson.dumps({"deletions": [], "entities": []})


# --- the bicycle ---------------------------------------------------------------------------

def bike_transforms(stamp_ns: int, x_front: float, y_front: float, heading: float, lean: float,
                    length: float) -> Json:
    """``world → bicycle`` at ``stamp_ns`` [ns] as a ``foxglove.FrameTransforms``.

    ``x_front``/``y_front``: the front of the footprint [m] (``bike.x``, ``bike.y``);
    ``heading`` [rad, 0 = +x, counter-clockwise] (``bike.heading``); ``lean`` [rad,
    positive to the right] (``bike.lean``, 0 for a bicycle that does not lean); ``length``:
    the footprint's [m]. The frame's origin is the footprint's centre on the ground, half a
    length behind the front; its rotation is the yaw by ``heading`` about z, then the roll
    by ``lean`` about the new x: a roll by +φ about x (forward) takes the top of the
    bicycle towards −y, to the rider's right, so positive lean is a positive roll.
    """
    cos_h, sin_h = math.cos(heading), math.sin(heading)
    half_length = 0.5 * length
    half_yaw, half_roll = 0.5 * heading, 0.5 * lean
    cy, sy, cr, sr = math.cos(half_yaw), math.sin(half_yaw), math.cos(half_roll), math.sin(half_roll)
    sec, nsec = divmod(stamp_ns, _NS_PER_S)
    return {"transforms": [{
        "timestamp": {"sec": sec, "nsec": nsec},
        "parent_frame_id": WORLD_FRAME,
        "child_frame_id": BICYCLE_FRAME,
        "translation": {"x": x_front - half_length * cos_h, "y": y_front - half_length * sin_h,
                        "z": 0.0},
        # q_yaw(heading) ⊗ q_roll(lean), Hamilton product
        "rotation": {"x": cy * sr, "y": sy * sr, "z": sy * cr, "w": cy * cr},
    }]}


WHEEL_DIAMETER: Final = 0.70
"""m; a 28-inch (ISO 622) wheel with its tyre. A footprint shorter than 2.5 wheel diameters
gets wheels of 0.4 × its length."""
TYRE_WIDTH: Final = 0.05
"""m"""
TUBE: Final = 0.04
"""m; the frame tubes' thickness."""
SADDLE_HEIGHT: Final = 0.95
"""m above the ground."""
HANDLEBAR_HEIGHT: Final = 1.05
"""m above the ground."""
SHOULDER_HEIGHT: Final = 1.45
"""m above the ground, a seated adult leaning slightly forward."""
HEAD_DIAMETER: Final = 0.24
"""m, with a helmet."""
HEAD_HEIGHT: Final = SHOULDER_HEIGHT + 0.08 + 0.5 * HEAD_DIAMETER
"""m; the head's centre above the ground."""

_FRAME_COLOUR: Final = (0.10, 0.25, 0.55, 1.0)
_TYRE_COLOUR: Final = (0.05, 0.05, 0.05, 1.0)
_RIDER_COLOUR: Final = (1.0, 0.55, 0.0, 1.0)  # a high-visibility jacket
_HELMET_COLOUR: Final = (0.9, 0.9, 0.9, 1.0)


def _pitch_quaternion(angle: float) -> tuple[float, float, float, float]:
    """Rotation about y by ``angle`` [rad]."""
    return 0.0, math.sin(0.5 * angle), 0.0, math.cos(0.5 * angle)


def _bar(a: tuple[float, float], b: tuple[float, float], thickness: float, colour: Json,
         y: float = 0.0, depth: float | None = None) -> Json:
    """A cube from ``a`` to ``b`` (x, z in the bicycle frame [m]) in the plane y = ``y``."""
    (ax, az), (bx, bz) = a, b
    length = math.hypot(bx - ax, bz - az)
    # A rotation by θ about y takes +x to (cos θ, 0, −sin θ): θ = −atan2(dz, dx).
    quaternion = _pitch_quaternion(-math.atan2(bz - az, bx - ax))
    return {"pose": _pose(0.5 * (ax + bx), y, 0.5 * (az + bz), quaternion),
            "size": _point(length, thickness if depth is None else depth, thickness), "color": colour}


def bike_scene(length: float, width: float) -> Json:
    """The bicycle and its rider as a ``foxglove.SceneUpdate`` in frame ``bicycle``
    (frame-locked, stamp 0, lifetime 0 = forever); publish it once.

    ``length``/``width``: the footprint [m] (the experiment's ``bicycle.length`` and
    ``bicycle.width``): the wheels touch its front and back, the handlebar spans its width
    (at most 0.7 m). Entity ``bicycle``: two wheels (cylinders about y), a diamond frame,
    fork, saddle and handlebar (cubes); entity ``rider``: legs, torso and arms (cubes) and
    the head (a sphere, centre :data:`HEAD_HEIGHT` above the ground, above the saddle).
    Heights are those of an adult on a city bicycle; lengths along x scale with the
    wheelbase.
    """
    if not (length > 0 and width > 0):
        raise ValueError(f"a bicycle needs a positive length and width, got {length} × {width}")
    diameter = min(WHEEL_DIAMETER, 0.4 * length)
    r = 0.5 * diameter
    rear, front = -0.5 * length + r, 0.5 * length - r
    base = front - rear  # wheelbase [m]
    frame_colour, tyre_colour = _rgba(*_FRAME_COLOUR), _rgba(*_TYRE_COLOUR)
    bracket = (rear + 0.41 * base, r - 0.07)  # bottom bracket, 7 cm below the axles
    seat_top = (rear + 0.30 * base, SADDLE_HEIGHT - 0.12)
    saddle = (rear + 0.28 * base, SADDLE_HEIGHT)
    head_top = (front - 0.17 * base, HANDLEBAR_HEIGHT - 0.17)
    head_bottom = (front - 0.13 * base, r + 0.30)
    bar = (front - 0.20 * base, HANDLEBAR_HEIGHT)
    handlebar_width = min(width, 0.7)
    quarter_turn_about_x = (math.sin(math.pi / 4), 0.0, 0.0, math.cos(math.pi / 4))
    wheels = [{"pose": _pose(x, 0.0, r, quarter_turn_about_x), "size": _point(diameter, diameter, TYRE_WIDTH),
               "bottom_scale": 1.0, "top_scale": 1.0, "color": tyre_colour} for x in (rear, front)]
    frame = [
        _bar((rear, r), bracket, TUBE, frame_colour),          # chain stay
        _bar((rear, r), seat_top, TUBE, frame_colour),         # seat stay
        _bar(bracket, seat_top, TUBE, frame_colour),           # seat tube
        _bar(bracket, head_bottom, TUBE, frame_colour),        # down tube
        _bar(seat_top, head_top, TUBE, frame_colour),          # top tube
        _bar(head_bottom, head_top, TUBE, frame_colour),       # head tube
        _bar((front, r), head_bottom, TUBE, frame_colour),     # fork
        _bar(head_top, bar, TUBE, frame_colour),               # stem
        _bar(seat_top, saddle, TUBE, frame_colour),            # seat post
        {"pose": _pose(saddle[0], 0.0, saddle[1] + 0.03), "size": _point(0.26, 0.15, 0.06),
         "color": _rgba(0.1, 0.1, 0.1)},                      # saddle
        {"pose": _pose(bar[0], 0.0, bar[1]), "size": _point(TUBE, handlebar_width, TUBE),
         "color": frame_colour},                               # handlebar
    ]
    rider_colour = _rgba(*_RIDER_COLOUR)
    hip = (saddle[0] + 0.02, SADDLE_HEIGHT + 0.10)
    shoulder = (hip[0] + 0.22 * base, SHOULDER_HEIGHT)
    head = (shoulder[0] + 0.05, HEAD_HEIGHT)
    hand_y = 0.5 * handlebar_width - 0.05
    rider = [
        _bar(hip, shoulder, 0.22, rider_colour, depth=0.36),   # torso
        *(_bar(hip, (bracket[0] + 0.05, bracket[1] + 0.12), 0.12, _rgba(0.15, 0.15, 0.2), y=side)
          for side in (0.11, -0.11)),                           # legs, feet on the pedals
        *(_bar(shoulder, (bar[0], bar[1]), 0.08, rider_colour, y=side)
          for side in (hand_y, -hand_y)),                       # arms
    ]
    head_sphere = {"pose": _pose(head[0], 0.0, head[1]),
                   "size": _point(HEAD_DIAMETER, 0.9 * HEAD_DIAMETER, HEAD_DIAMETER),
                   "color": _rgba(*_HELMET_COLOUR)}
    return _scene([
        _entity(BICYCLE_FRAME, "bicycle", frame_locked=True, cylinders=wheels, cubes=frame),
        _entity(BICYCLE_FRAME, "rider", frame_locked=True, cubes=rider, spheres=[head_sphere]),
    ])


# --- the motion platform ------------------------------------------------------------------
PLATFORM_FRAME: Final = "platform"
PLATFORM_PLATE: Final = (1.8, 0.9, 0.06)
"""m; the plate drawn for the platform: length, width, thickness (a picture, not geometry)."""
_PLATFORM_COLOUR: Final = (0.35, 0.45, 0.75, 0.6)


def platform_transform(stamp_ns: int, pose: Sequence[float]) -> Json:
    """``bicycle → platform`` at ``stamp_ns`` [ns]: the platform's pose relative to home
    (``platform.pose``: x, y, z [m], roll, pitch, yaw [rad] with x forward, y left, z up;
    roll positive right side down, pitch nose down, yaw nose left, applied z-y-x), so
    the replay shows the platform moving under the bicycle."""
    x, y, z, roll, pitch, yaw = pose
    cr, sr = math.cos(0.5 * roll), math.sin(0.5 * roll)
    cp, sp = math.cos(0.5 * pitch), math.sin(0.5 * pitch)
    cy, sy = math.cos(0.5 * yaw), math.sin(0.5 * yaw)
    sec, nsec = divmod(stamp_ns, _NS_PER_S)
    return {
        "timestamp": {"sec": sec, "nsec": nsec},
        "parent_frame_id": BICYCLE_FRAME,
        "child_frame_id": PLATFORM_FRAME,
        "translation": {"x": x, "y": y, "z": z},
        # q_z(yaw) ⊗ q_y(pitch) ⊗ q_x(roll), Hamilton product
        "rotation": {"x": cy * cp * sr - sy * sp * cr, "y": cy * sp * cr + sy * cp * sr,
                     "z": sy * cp * cr - cy * sp * sr, "w": cy * cp * cr + sy * sp * sr},
    }


def platform_scene() -> Json:
    """The platform as a plate under the bicycle, in frame ``platform`` (publish once)."""
    length, width, thickness = PLATFORM_PLATE
    plate = {"pose": _pose(0.0, 0.0, -0.5 * thickness), "size": _point(length, width, thickness),
             "color": _rgba(*_PLATFORM_COLOUR)}
    return _scene([_entity(PLATFORM_FRAME, "platform", frame_locked=True, cubes=[plate])])
