"""The scene protocol's ``world`` message: everything the participant sees that does not move
(docs/scene-protocol.md)."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any, Final

from bikesim.display.protocol import VERSION, Message
from bikesim.display.settings import SCREEN_PRESETS, DisplaySettings
from bikesim.foundation.geometry import LaneCrossing, RiderPath
from bikesim.foundation.network import LaneShape
from bikesim.foundation.road import MARKING_WIDTH, Point2, road_lane, road_lines
from bikesim.foundation.streams import VEHICLE_TYPES
from bikesim.record.foxglove_scene import DEFAULT_VEHICLE_HEIGHT, HEAD_HEIGHT, VEHICLE_HEIGHTS

PAVEMENT_WIDTH: Final = 3.0
"""m of pavement drawn beyond each kerb (assumed: a town street's footway)."""
KERB_HEIGHT: Final = 0.12
"""m; the kerb's upstand as drawn (assumed: a usual 10–12 cm kerb)."""
CROSSING_WIDTH: Final = 2.5
"""m; the width of the band drawn along the rider's path across the road (assumed)."""
CROSSING_OVERRUN: Final = 2.0
"""m the band runs on beyond the far edge of the last lane crossed."""


@dataclass(frozen=True)
class RiddenVehicle:
    """The participant's vehicle as the view needs it: its type (``bicycle`` or
    ``motorcycle``) and its length and width [m]."""

    kind: str
    length: float
    width: float


def _points(points: Sequence[Point2]) -> list[list[float]]:
    return [[x, y] for x, y in points]


def eye_height(settings: DisplaySettings, rig_head_height: float | None = None) -> float:
    """The participant's eye above the road [m]: the display's setting, else the rig's (the
    motion platform's ``head_height``), else the rider figure's head centre."""
    if settings.eye_height is not None:
        return settings.eye_height
    return HEAD_HEIGHT if rig_head_height is None else rig_head_height


def world_message(trial: dict[str, Any], lanes: Iterable[LaneShape],
                  crossings: Sequence[LaneCrossing], path: RiderPath, ridden: RiddenVehicle,
                  settings: DisplaySettings, rate_hz: float, roadside_seed: int,
                  eye: float) -> Message:
    """The world of one trial: every lane of the network with its borders, the white lines,
    the kerbs, the rider's crossing and the conflict points, the vehicle types, the ridden
    vehicle and the display settings, with ``rate_hz`` the rate the frames are sent at and
    ``eye`` the eye's height [m] (:func:`eye_height`)."""
    road = [road_lane(lane) for lane in lanes]
    lines = road_lines(road)
    far_edge = max((crossing.far_edge for crossing in crossings), default=0.0)
    return {
        "type": "world",
        "version": VERSION,
        "trial": trial,
        "lanes": [{"id": lane.sumo_lane, "edge": lane.edge, "index": lane.index,
                   "width": lane.width, "centreline": _points(lane.points),
                   "left": _points(lane.border(1)), "right": _points(lane.border(-1))}
                  for lane in road],
        "markings": [{"style": line.style, "points": _points(line.points), "width": MARKING_WIDTH}
                     for line in lines],
        "kerbs": [{"points": _points(line.points), "height": KERB_HEIGHT}
                  for line in lines if line.kerb],
        "pavement_width": PAVEMENT_WIDTH,
        "crossing": {"start": [path.start_x, path.start_y], "heading": path.heading,
                     "length": far_edge + CROSSING_OVERRUN, "width": CROSSING_WIDTH},
        "conflict_points": [{"lane": crossing.name, "point": list(path.point(crossing.conflict))}
                            for crossing in crossings],
        "vehicle_types": {name: {"length": kind.length, "width": kind.width,
                                 "height": VEHICLE_HEIGHTS.get(name, DEFAULT_VEHICLE_HEIGHT),
                                 "colour": list(kind.colour)}
                          for name, kind in VEHICLE_TYPES.items()},
        "roadside_seed": roadside_seed,
        "rider": {"vehicle": ridden.kind, "length": ridden.length, "width": ridden.width,
                  "eye_height": eye,
                  "eye_back": 0.5 * ridden.length},
        "display": {"preset": settings.preset, "rate_hz": rate_hz, "hfov_deg": settings.hfov_deg,
                    "near": settings.near, "far": settings.far,
                    "max_extrapolation_s": settings.max_extrapolation_s,
                    "screens": [{"name": name, "corners": {"bl": list(bl), "br": list(br),
                                                           "tl": list(tl)}}
                                for name, (bl, br, tl) in SCREEN_PRESETS[settings.preset].items()],
                    "sound": settings.sound_by_type(),
                    "sync_patch": (None if settings.sync_patch is None
                                   else settings.sync_patch.model_dump())},
    }
