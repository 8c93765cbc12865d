"""The road as it is drawn: each lane's surface between its borders, and the white lines.

Shared by every picture of the street (the Foxglove replay, :mod:`bikesim.record.foxglove_scene`,
and the participant's view, :mod:`bikesim.display.world`), so that they draw one road.
Coordinates are SUMO network coordinates [m].
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Final, Literal

from bikesim.foundation.geometry import LaneCrossing
from bikesim.foundation.network import LaneShape

MARKING_WIDTH: Final = 0.12
"""m; the narrow line of the German marking guidelines (RMS, Schmalstrich), drawn on the
lane borders."""
DASH_LENGTH: Final = 3.0
"""m; a lane separator's dash, and :data:`DASH_GAP` the gap between dashes: the urban
guide line ("Leitlinie innerorts", 3 m line, 6 m gap) of the RMS."""
DASH_GAP: Final = 6.0
MITER_LIMIT: Final = 4.0
"""A lane border at a bend is offset along the bisector, at most this many half-widths."""

Point2 = tuple[float, float]


@dataclass(frozen=True, slots=True)
class RoadLane:
    """A lane to draw: its name, SUMO lane, edge and index on the edge, its centreline
    (without repeated points) and width [m]."""

    name: str
    sumo_lane: str
    edge: str
    index: int
    points: tuple[Point2, ...]
    width: float

    def border(self, side: Literal[1, -1]) -> list[Point2]:
        """The lane's left (1) or right (-1) border."""
        return offset_polyline(self.points, side * 0.5 * self.width)


def road_lane(lane: LaneCrossing | LaneShape) -> RoadLane:
    """A scenario's crossed lane or a network's lane, as it is drawn."""
    if isinstance(lane, LaneShape):
        name, sumo_lane, edge, index, points = (lane.lane_id, lane.lane_id, lane.edge_id, lane.index,
                                                lane.points)
    else:
        name, sumo_lane, edge, index, points = (lane.name, lane.sumo_lane, lane.sumo_edge,
                                                lane.sumo_lane_index, lane.centreline.points)
    kept = [points[0]]
    for point in points[1:]:
        if math.dist(point, kept[-1]) > 1e-9:  # SUMO shapes may repeat a point
            kept.append(point)
    if len(kept) < 2:
        raise ValueError(f"lane {name!r} has no length to draw")
    return RoadLane(name, sumo_lane, edge, index, tuple(kept), lane.width)


def offset_polyline(points: Sequence[Point2], distance: float) -> list[Point2]:
    """The polyline ``distance`` [m] to the left of ``points`` (negative: to the right),
    with mitred bends."""
    directions = []
    for (ax, ay), (bx, by) in itertools.pairwise(points):
        length = math.hypot(bx - ax, by - ay)
        directions.append(((bx - ax) / length, (by - ay) / length))
    out = []
    last = len(points) - 1
    for i, (x, y) in enumerate(points):
        if i in (0, last):
            ux, uy = directions[0 if i == 0 else -1]
            nx, ny, scale = -uy, ux, 1.0
        else:
            (ax, ay), (bx, by) = directions[i - 1], directions[i]
            mx, my = ax + bx, ay + by
            norm = math.hypot(mx, my)
            if norm < 1e-9:  # the shape turns back on itself: no bisector
                nx, ny, scale = -ay, ax, 1.0
            else:
                nx, ny = -my / norm, mx / norm
                cos_half = nx * -ay + ny * ax  # between the bisector's and a segment's normal
                scale = 1.0 / max(cos_half, 1.0 / MITER_LIMIT)
        out.append((x + distance * scale * nx, y + distance * scale * ny))
    return out


def dashes(points: Sequence[Point2], dash: float, gap: float) -> list[Point2]:
    """Pairs of end points of the dashes along a polyline, starting with a dash."""
    out: list[Point2] = []
    period = dash + gap
    travelled = 0.0  # along the polyline at the start of the current segment
    for (ax, ay), (bx, by) in itertools.pairwise(points):
        length = math.hypot(bx - ax, by - ay)
        ux, uy = (bx - ax) / length, (by - ay) / length
        # The period (dash and gap) under way where this segment starts.
        k = math.floor(travelled / period)
        while (start := k * period - travelled) < length:
            end = min(start + dash, length)
            start = max(start, 0.0)
            if end > start:
                out.append((ax + start * ux, ay + start * uy))
                out.append((ax + end * ux, ay + end * uy))
            k += 1
        travelled += length
    return out


@dataclass(frozen=True, slots=True)
class RoadLine:
    """A white line: ``solid`` (a polyline) or ``dashed`` (the end points of each dash in
    turn). ``kerb``: a solid line on the road's outer edge, which no other lane shares (the
    pavement lies beyond it)."""

    style: Literal["solid", "dashed"]
    points: tuple[Point2, ...]
    kerb: bool = False


def road_lines(lanes: Iterable[RoadLane]) -> list[RoadLine]:
    """The white lines on the lane borders: a border between two lanes of one edge (one
    direction) is dashed (:data:`DASH_LENGTH` line, :data:`DASH_GAP` gap); every other
    border, the road's edges and the line between opposing directions, is solid, and
    drawn once where two lanes share it (both shapes with the same vertices, as on the
    parametric streets). A solid border that only one lane has is a kerb."""
    lanes = list(lanes)
    indices_by_edge: dict[str, set[int]] = {}
    for lane in lanes:
        indices_by_edge.setdefault(lane.edge, set()).add(lane.index)
    lines: list[RoadLine] = []
    solid: dict[tuple[Point2, ...], tuple[int, tuple[Point2, ...]]] = {}
    order: list[tuple[Point2, ...]] = []

    def add_solid(points: list[Point2]) -> None:
        key = tuple(sorted((round(x, 2), round(y, 2)) for x, y in points))
        if key in solid:
            solid[key] = (solid[key][0] + 1, solid[key][1])
        else:
            solid[key] = (1, tuple(points))
            order.append(key)
            lines.append(RoadLine("solid", tuple(points)))

    for lane in lanes:
        neighbours = indices_by_edge[lane.edge]
        left = lane.border(1)  # SUMO's lane index grows from right to left
        if lane.index + 1 in neighbours:
            dashed = dashes(left, DASH_LENGTH, DASH_GAP)
            if dashed:
                lines.append(RoadLine("dashed", tuple(dashed)))
        else:
            add_solid(left)
        if lane.index - 1 not in neighbours:
            add_solid(lane.border(-1))
    kerbs = {solid[key][1] for key in order if solid[key][0] == 1}
    return [RoadLine(line.style, line.points, kerb=line.style == "solid" and line.points in kerbs)
            for line in lines]
