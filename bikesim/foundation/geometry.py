"""Plane geometry of a crossing: the rider's path, lanes and footprints.

Coordinates are SUMO network coordinates [m]. Headings here are
mathematical (radians, 0 = +x, counter-clockwise); SUMO angles are navigation
degrees (0 = north, clockwise) and are converted at the adapter.
"""

from __future__ import annotations

import bisect
import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class RiderPath:
    """The rider's straight path: its start (the bicycle's front at the kerb) and heading."""

    start_x: float
    start_y: float
    heading: float  # rad, mathematical convention

    def point(self, s: float) -> tuple[float, float]:
        """The point ``s`` metres along the path."""
        return (self.start_x + s * math.cos(self.heading),
                self.start_y + s * math.sin(self.heading))


class LaneCentreline:
    """A lane's centreline as SUMO places vehicles on it.

    SUMO puts a vehicle's front at lane position ``pos`` on the shape at
    ``pos · (shape length / lane length)`` and heads it along that segment, so
    position and angle follow from the lane position alone.
    """

    __slots__ = ("_cumulative", "_factor", "_points", "_segments", "pose_at", "straight")

    def __init__(self, points: Sequence[tuple[float, float]], lane_length: float) -> None:
        self._points = tuple(points)
        cumulative = [0.0]
        segments = []
        for (ax, ay), (bx, by) in itertools.pairwise(self._points):
            length = math.hypot(bx - ax, by - ay)
            cumulative.append(cumulative[-1] + length)
            if length > 0:
                ux, uy = (bx - ax) / length, (by - ay) / length
            else:
                ux, uy = 1.0, 0.0
            angle = (90.0 - math.degrees(math.atan2(uy, ux))) % 360.0
            segments.append((ax, ay, ux, uy, angle))
        self._cumulative = tuple(cumulative)
        self._segments = tuple(segments)
        self._factor = cumulative[-1] / lane_length if lane_length > 0 else 1.0
        self.pose_at = self._pose_on_straight if len(segments) == 1 else self._pose_on_polyline
        """(x [m], y [m], SUMO angle [deg]) of a vehicle front at lane position ``pos``."""
        self.straight: tuple[float, float, float, float, float] | None = None
        """For a one-segment lane, (x0, y0, dx, dy, angle): the front at lane position ``pos``
        is at (x0 + dx·pos, y0 + dy·pos) [m], SUMO angle ``angle`` [deg], exactly as
        :attr:`pose_at` computes it; None for a bent lane."""
        if len(segments) == 1:
            ax, ay, ux, uy, angle = segments[0]
            self.straight = (ax, ay, self._factor * ux, self._factor * uy, angle)

    @property
    def points(self) -> tuple[tuple[float, float], ...]:
        """SUMO's shape points of the lane centre [m]."""
        return self._points

    def lane_position(self, along_shape: float) -> float:
        """SUMO's lane position [m] of the point ``along_shape`` metres along the drawn shape."""
        return along_shape / self._factor

    def _pose_on_straight(self, pos: float) -> tuple[float, float, float]:
        ax, ay, dx, dy, angle = self.straight  # type: ignore[misc]
        return ax + dx * pos, ay + dy * pos, angle

    def _pose_on_polyline(self, pos: float) -> tuple[float, float, float]:
        offset = pos * self._factor
        index = bisect.bisect_right(self._cumulative, offset) - 1
        index = min(max(index, 0), len(self._segments) - 1)
        ax, ay, ux, uy, angle = self._segments[index]
        along = offset - self._cumulative[index]
        return ax + along * ux, ay + along * uy, angle


@dataclass(frozen=True, slots=True)
class LaneCrossing:
    """Where the rider's path crosses one lane.

    ``name`` is the scenario's lane name; ``sumo_lane`` the SUMO lane id, on
    edge ``sumo_edge`` at lane index ``sumo_lane_index``; ``index`` the order
    in which the rider meets the lane (0 = nearest).
    ``conflict_lane_pos`` is the conflict point's position along the lane
    [m from the lane start]; ``near_edge``/``conflict``/``far_edge`` are
    distances along the rider's path [m]; ``crossing_sine`` is |sin| of the angle
    between the path and the lane (1 at right angles).
    """

    name: str
    sumo_lane: str
    sumo_edge: str
    sumo_lane_index: int
    index: int
    conflict_x: float
    conflict_y: float
    conflict_lane_pos: float
    near_edge: float
    conflict: float
    far_edge: float
    width: float
    crossing_sine: float
    centreline: LaneCentreline


def intersect_path_with_polyline(
    path: RiderPath, shape: Sequence[tuple[float, float]]
) -> tuple[float, float, float] | None:
    """First crossing of the path's line with a polyline.

    Returns (s along the path, distance along the polyline, sine of the
    crossing angle) or None when the line misses it.
    """
    ux, uy = math.cos(path.heading), math.sin(path.heading)
    along = 0.0
    for (ax, ay), (bx, by) in itertools.pairwise(shape):
        dx, dy = bx - ax, by - ay
        seg_len = math.hypot(dx, dy)
        denom = ux * dy - uy * dx  # cross(u, d)
        if seg_len == 0.0 or abs(denom) < 1e-12:
            along += seg_len
            continue
        # Solve start + s·u = a + r·d for s and r.
        wx, wy = ax - path.start_x, ay - path.start_y
        s = (wx * dy - wy * dx) / denom
        r = (wx * uy - wy * ux) / denom
        if 0.0 <= r <= 1.0:
            return s, along + r * seg_len, denom / seg_len
        along += seg_len
    return None


Footprint = tuple[float, float, float, float, float]
"""An oriented rectangle: centre x, centre y, heading [rad], length, width [m]."""


def _separating_axes(a: Footprint, b: Footprint) -> tuple[tuple[float, float, float], ...]:
    """The four edge normals (x, y) of two rectangles, each with the sum of the rectangles'
    half-extents along it [m]: they are apart along a normal when their centres are further
    apart along it than that sum. One computation for :func:`footprints_overlap` and
    :func:`time_to_overlap`, so that the two agree to the last bit on whether a pair touches.

    Along its own length a rectangle reaches half its length, and the other one
    ``half length·|cos Δ| + half width·|sin Δ|``, Δ the angle between their headings.
    """
    ah, half_al, half_aw = a[2], 0.5 * a[3], 0.5 * a[4]
    bh, half_bl, half_bw = b[2], 0.5 * b[3], 0.5 * b[4]
    ca, sa, cb, sb = math.cos(ah), math.sin(ah), math.cos(bh), math.sin(bh)
    cos_between, sin_between = abs(ca * cb + sa * sb), abs(sa * cb - ca * sb)
    return ((ca, sa, half_al + (half_bl * cos_between + half_bw * sin_between)),
            (-sa, ca, half_aw + (half_bl * sin_between + half_bw * cos_between)),
            (cb, sb, (half_al * cos_between + half_aw * sin_between) + half_bl),
            (-sb, cb, (half_al * sin_between + half_aw * cos_between) + half_bw))


def footprints_overlap(a: Footprint, b: Footprint) -> bool:
    """Whether two oriented rectangles are in contact: True when they share at least one
    point, so two that only touch (along an edge or at a corner, distance 0) count.

    Contact is what bikesim calls a collision (DESIGN.md, Measures): the footprints are the
    bodies' outlines, and a bicycle touched by a car has been hit, however lightly. It is
    the separating-axis test on closed rectangles, on the axes of :func:`_separating_axes`.
    """
    dx, dy = b[0] - a[0], b[1] - a[1]
    # Cheap reject on the bounding circles first: almost every pair is far apart. The
    # margin of a part in 10⁹ keeps rounding from rejecting two rectangles that touch
    # corner to corner, whose centres are exactly the two half-diagonals apart.
    circles = 0.5 * (math.hypot(a[3], a[4]) + math.hypot(b[3], b[4]))
    if dx * dx + dy * dy > circles * circles * (1.0 + 1e-9):
        return False
    (n1x, n1y, reach1), (n2x, n2y, reach2), (n3x, n3y, reach3), (n4x, n4y, reach4) = (
        _separating_axes(a, b))
    return (abs(dx * n1x + dy * n1y) <= reach1 and abs(dx * n2x + dy * n2y) <= reach2
            and abs(dx * n3x + dy * n3y) <= reach3 and abs(dx * n4x + dy * n4y) <= reach4)


def sumo_angle_to_heading(angle_deg: float) -> float:
    """SUMO navigation angle (deg, 0 = north, clockwise) to a mathematical heading [rad]."""
    return math.radians(90.0 - angle_deg)


def _corner_distances(a: Footprint, b: Footprint) -> float:
    """The smallest distance from a corner of ``a`` to rectangle ``b`` [m]: in ``b``'s own
    frame a point's distance to it is the length of its excess over the half sizes."""
    ax, ay, ah, al, aw = a
    bx, by, bh, bl, bw = b
    ca, sa, cb, sb = math.cos(ah), math.sin(ah), math.cos(bh), math.sin(bh)
    hl, hw, half_l, half_w = 0.5 * al, 0.5 * aw, 0.5 * bl, 0.5 * bw
    # Corner (i, j), i and j ±1, lies at (ax + i·hl·ca − j·hw·sa, ay + i·hl·sa + j·hw·ca):
    # a product with ±1 only flips the sign and x + (−y) is x − y, so the four
    # corners below are those sums to the bit, in the same order.
    lc, ls, wc, ws = hl * ca, hl * sa, hw * ca, hw * sa
    best = math.inf
    for dx, dy in ((ax + lc - ws - bx, ay + ls + wc - by), (ax - lc - ws - bx, ay - ls + wc - by),
                   (ax - lc + ws - bx, ay - ls - wc - by), (ax + lc + ws - bx, ay + ls - wc - by)):
        along = abs(dx * cb + dy * sb) - half_l
        across = abs(-dx * sb + dy * cb) - half_w
        # max(v, 0.0) and min(best, d) as the built-ins decide them (NaN kept alike).
        distance = math.hypot(0.0 if along < 0.0 else along, 0.0 if across < 0.0 else across)
        if distance < best:
            best = distance
    return best


def footprint_distance(a: Footprint, b: Footprint) -> float:
    """Shortest distance between two oriented rectangles [m]; 0 in contact (:func:`footprints_overlap`).

    Two disjoint convex polygons are closest at a corner of one of them, so the
    distance is the smaller of the corners of each to the other rectangle.
    """
    if footprints_overlap(a, b):
        return 0.0
    return min(_corner_distances(a, b), _corner_distances(b, a))


def time_to_overlap(a: Footprint, a_velocity: tuple[float, float], b: Footprint,
                    b_velocity: tuple[float, float], horizon: float) -> float:
    """Time-to-collision [s]: the first time in [0, ``horizon``] at which the rectangles
    would be in contact (:func:`footprints_overlap`) if both kept their velocity [m/s] and
    heading (Hayward 1972's constant-velocity TTC); inf if they would not be within
    ``horizon`` [s].

    Touching counts, as it does for a collision:

    - rectangles in contact now have a TTC of 0, whether they are closing or moving apart:
      it is 0 exactly when :func:`footprints_overlap` is True, which is when the collision
      detector sees a collision;
    - rectangles that are apart have as TTC the instant they first touch. Just after it
      they overlap, unless the motion only grazes (a corner meets a corner, or an edge
      slides along an edge): that is contact too, and its first instant is the TTC.

    Exact for straight-line motion: on each separating axis (the rectangles' four edge
    normals) the projections approach linearly, so the times they touch or overlap on that
    axis form a closed interval, and the rectangles are in contact when all four intervals
    are.
    """
    dx, dy = b[0] - a[0], b[1] - a[1]
    wx, wy = b_velocity[0] - a_velocity[0], b_velocity[1] - a_velocity[1]
    enter, leave = 0.0, horizon
    for nx, ny, reach in _separating_axes(a, b):
        gap = dx * nx + dy * ny
        closing = wx * nx + wy * ny
        if closing == 0.0:
            if abs(gap) > reach:
                return math.inf
            continue
        t1, t2 = (-reach - gap) / closing, (reach - gap) / closing
        if t1 > t2:
            t1, t2 = t2, t1
        # max(enter, t1) and min(leave, t2), as the built-ins decide them.
        if t1 > enter:
            enter = t1
        if t2 < leave:
            leave = t2
        if enter > leave:
            return math.inf
    return enter
