"""Minimum distance and time-to-collision: closed forms, brute force, and whole trials."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from bikesim.foundation.geometry import (
    Footprint,
    footprint_distance,
    footprints_overlap,
    sumo_angle_to_heading,
    time_to_overlap,
)
from bikesim.traffic.proximity import ProximityMeter
from tests.session.test_trial_measures import experiment_file, run


def test_distance_between_parallel_rectangles_is_the_gap_between_their_sides() -> None:
    a: Footprint = (0.0, 0.0, 0.0, 4.0, 2.0)
    assert footprint_distance(a, (10.0, 0.0, 0.0, 4.0, 2.0)) == pytest.approx(6.0, abs=1e-12)
    assert footprint_distance(a, (0.0, 5.0, math.pi, 4.0, 2.0)) == pytest.approx(3.0, abs=1e-12)
    # Corner to corner: offsets of 3 m and 4 m between the nearest corners.
    assert footprint_distance(a, (7.0, 6.0, 0.0, 4.0, 2.0)) == pytest.approx(5.0, abs=1e-12)
    assert footprint_distance(a, (1.0, 0.5, 0.3, 4.0, 2.0)) == 0.0


def test_a_diamond_is_closest_at_its_tip() -> None:
    # A unit square turned 45° has its tip √2/2 from its centre.
    a: Footprint = (0.0, 0.0, 0.0, 2.0, 2.0)
    b: Footprint = (3.0, 0.0, math.pi / 4, 1.0, 1.0)
    assert footprint_distance(a, b) == pytest.approx(2.0 - math.sqrt(0.5), abs=1e-12)


def footprint_corners(f: Footprint) -> tuple[tuple[float, float], ...]:
    """The four corners of an oriented rectangle, counter-clockwise."""
    x, y, heading, length, width = f
    c, s = math.cos(heading), math.sin(heading)
    hl, hw = 0.5 * length, 0.5 * width
    return tuple((x + i * hl * c - j * hw * s, y + i * hl * s + j * hw * c)
                 for i, j in ((1, 1), (-1, 1), (-1, -1), (1, -1)))


def _boundary(f: Footprint, per_edge: int = 400) -> list[tuple[float, float]]:
    corners = footprint_corners(f)
    points = []
    for k in range(4):
        (ax, ay), (bx, by) = corners[k], corners[(k + 1) % 4]
        points += [(ax + (bx - ax) * i / per_edge, ay + (by - ay) * i / per_edge)
                   for i in range(per_edge)]
    return points


footprints = st.tuples(st.floats(-8, 8), st.floats(-8, 8), st.floats(-math.pi, math.pi),
                       st.floats(0.5, 12), st.floats(0.3, 3))


@settings(max_examples=40, deadline=None)
@given(footprints, footprints)
def test_distance_is_the_closest_pair_of_boundary_points(a: Footprint, b: Footprint) -> None:
    distance = footprint_distance(a, b)
    assert distance == footprint_distance(b, a)
    if footprints_overlap(a, b):
        assert distance == 0.0
        return
    brute = min(math.hypot(px - qx, py - qy) for px, py in _boundary(a, 60) for qx, qy in _boundary(b, 60))
    longest_step = max(a[3], a[4], b[3], b[4]) / 60
    assert distance <= brute + 1e-12
    assert brute - distance <= longest_step


def _point_to_rectangle(px: float, py: float, f: Footprint) -> float:
    """A point's distance to a rectangle: in the rectangle's own frame, the length of the
    point's excess over its half length and half width."""
    x, y, heading, length, width = f
    c, s = math.cos(heading), math.sin(heading)
    dx, dy = px - x, py - y
    along = abs(dx * c + dy * s) - 0.5 * length
    across = abs(-dx * s + dy * c) - 0.5 * width
    return math.hypot(max(along, 0.0), max(across, 0.0))


@settings(max_examples=200, deadline=None)
@given(footprints, footprints)
def test_the_distance_of_rectangles_apart_is_that_of_the_nearest_corner_to_the_bit(
        a: Footprint, b: Footprint) -> None:
    """Two disjoint rectangles are closest at a corner of one of them; the distance is
    computed corner by corner from the corners as footprint_corners writes them, in the
    same floating-point operations, so it agrees exactly, not only to rounding."""
    if footprints_overlap(a, b):
        return
    nearest = min(min(_point_to_rectangle(px, py, b) for px, py in footprint_corners(a)),
                  min(_point_to_rectangle(qx, qy, a) for qx, qy in footprint_corners(b)))
    assert footprint_distance(a, b) == nearest


def test_head_on_time_to_collision_is_the_gap_over_the_closing_speed() -> None:
    a: Footprint = (0.0, 0.0, 0.0, 2.0, 1.0)
    b: Footprint = (10.0, 0.0, math.pi, 2.0, 1.0)
    assert time_to_overlap(a, (1.0, 0.0), b, (-4.0, 0.0), 10.0) == pytest.approx(8.0 / 5.0)
    assert time_to_overlap(a, (1.0, 0.0), b, (4.0, 0.0), 10.0) == math.inf  # moving apart
    assert time_to_overlap(a, (0.0, 0.0), b, (-0.5, 0.0), 10.0) == math.inf  # beyond the horizon
    assert time_to_overlap(a, (0.0, 0.0), (0.5, 0.0, 0.0, 2.0, 1.0), (0.0, 0.0), 10.0) == 0.0


def test_a_car_crossing_a_bicycles_path_hits_it_when_its_front_reaches_the_bicycles_side() -> None:
    """A bicycle 1.75 × 0.6 m rides north at 3 m/s, its centre at y = −5 (front at
    −4.125); a car 4.5 × 1.8 m drives east at 10 m/s along y = 0, its front 20 m west
    of the path. They touch when the bicycle is in the car's band and the car in the
    bicycle's, whichever happens later."""
    bike: Footprint = (0.0, -5.0, math.pi / 2, 1.75, 0.6)
    car: Footprint = (-22.25, 0.0, 0.0, 4.5, 1.8)
    ttc = time_to_overlap(bike, (0.0, 3.0), car, (10.0, 0.0), 10.0)
    # The bicycle is between y = −0.9 − 1.75 and y = 0.9 (in the lane) for
    # t in [3.225/3, (3.225 + 1.8 + 1.75)/3]; the car covers x = −0.3…0.3 for
    # t in [19.7/10, (19.7 + 0.6 + 4.5)/10]. Contact starts when both hold.
    assert ttc == pytest.approx(max(3.225 / 3, 19.7 / 10), abs=1e-12)


def moved(f: Footprint, v: tuple[float, float], t: float) -> Footprint:
    """The footprint ``f`` after ``t`` s at velocity ``v`` [m/s], heading kept."""
    return (f[0] + v[0] * t, f[1] + v[1] * t, f[2], f[3], f[4])


CONTACT_TOLERANCE = 1e-9
"""m: how far apart two footprints may be found at the instant the time-to-collision says
they touch, and how deep in each other at an instant they are said to be apart. Moving
positions of a few hundred metres in floats rounds them by about 1e-13 m."""


def deeper_than_tolerance(a: Footprint, b: Footprint) -> bool:
    """Whether ``a`` and ``b`` overlap even with ``a`` shrunk by the tolerance on every side."""
    return footprints_overlap((a[0], a[1], a[2], a[3] - 2 * CONTACT_TOLERANCE,
                               a[4] - 2 * CONTACT_TOLERANCE), b)


def test_touching_footprints_are_in_contact_and_their_time_to_collision_is_zero_even_moving_apart(
        ) -> None:
    """Touching is contact, as for a collision: distance 0, TTC 0, whatever the motion."""
    square: Footprint = (0.0, 0.0, 0.0, 1.0, 1.0)
    for other in [(0.0, 1.0, 0.0, 1.0, 1.0),  # edge to edge
                  (1.0, 1.0, 0.0, 1.0, 1.0),  # corner to corner
                  (1.0, 0.0, math.pi / 2, 1.0, 1.0)]:  # edge to edge, turned a right angle
        assert footprints_overlap(square, other) and footprints_overlap(other, square)
        assert footprint_distance(square, other) == 0.0
        away = (other[0], other[1])  # along the line between the centres: they separate
        assert time_to_overlap(square, (0.0, 0.0), other, away, 10.0) == 0.0
        assert time_to_overlap(other, away, square, (0.0, 0.0), 10.0) == 0.0
        assert footprint_distance(square, moved(other, away, 1e-3)) > 0.0
    assert not footprints_overlap(square, (0.0, 1.0 + 1e-12, 0.0, 1.0, 1.0))


def test_a_grazing_contact_is_a_collision_at_its_first_instant() -> None:
    """A corner that meets a corner and goes on, and an edge that slides along an edge, touch
    without ever overlapping: their TTC is the instant they first touch."""
    square: Footprint = (0.0, 0.0, 0.0, 1.0, 1.0)
    # The other square's lower-left corner runs along x + y = 1, which touches the first
    # square only at its corner (0.5, 0.5): reached at t = 1 s, left at once.
    corner_to_corner = (0.0, 2.0, 0.0, 1.0, 1.0)
    assert time_to_overlap(square, (0.0, 0.0), corner_to_corner, (1.0, -1.0), 10.0) == 1.0
    for t in (0.999, 1.001):
        assert footprint_distance(square, moved(corner_to_corner, (1.0, -1.0), t)) > 0.0
    # This one's bottom edge lies on the first square's top (y = 0.5 m); moving left at
    # 1 m/s from x = 2.5…3.5 m, the edges share points from t = 2 s to t = 4 s.
    sliding = (3.0, 1.0, 0.0, 1.0, 1.0)
    assert time_to_overlap(square, (0.0, 0.0), sliding, (-1.0, 0.0), 10.0) == 2.0
    assert footprints_overlap(square, moved(sliding, (-1.0, 0.0), 3.0))
    assert not deeper_than_tolerance(square, moved(sliding, (-1.0, 0.0), 3.0))


velocities_a = st.tuples(st.floats(-10, 10), st.floats(-10, 10))
velocities_b = st.tuples(st.floats(-20, 20), st.floats(-20, 20))


@settings(max_examples=60, deadline=None)
@given(footprints, footprints, velocities_a, velocities_b)
# Touching, moving apart: in contact now, so 0.
@example(a=(0.0, 1.0, 0.0, 1.0, 1.0), b=(0.0, 0.0, 0.0, 1.0, 1.0), va=(0.0, 0.0), vb=(0.0, -1.0))
# Touching, sliding along each other; a corner grazing a corner; at rest and apart.
@example(a=(0.0, 0.0, 0.0, 1.0, 1.0), b=(0.0, 1.0, 0.0, 1.0, 1.0), va=(0.0, 0.0), vb=(3.0, 0.0))
@example(a=(0.0, 0.0, 0.0, 1.0, 1.0), b=(0.0, 2.0, 0.0, 1.0, 1.0), va=(0.0, 0.0), vb=(1.0, -1.0))
@example(a=(0.0, 0.0, 0.0, 1.0, 1.0), b=(3.0, 0.0, 0.0, 1.0, 1.0), va=(0.0, 0.0), vb=(0.0, 0.0))
def test_the_time_to_collision_is_the_first_instant_the_moved_rectangles_touch(
        a: Footprint, b: Footprint, va: tuple[float, float], vb: tuple[float, float]) -> None:
    ttc = time_to_overlap(a, va, b, vb, 10.0)
    assert ttc == time_to_overlap(b, vb, a, va, 10.0)
    # 0 exactly when they are in contact now, as the collision detector tests it.
    assert (ttc == 0.0) == footprints_overlap(a, b)
    samples = [i * 0.01 for i in range(1001)]
    if math.isinf(ttc):
        # Never in contact within the horizon: not in each other at any sampled time.
        assert not any(deeper_than_tolerance(moved(a, va, t), moved(b, vb, t)) for t in samples)
        return
    assert 0.0 <= ttc <= 10.0
    assert footprint_distance(moved(a, va, ttc), moved(b, vb, ttc)) <= CONTACT_TOLERANCE
    assert not any(deeper_than_tolerance(moved(a, va, t), moved(b, vb, t))
                   for t in [*samples, ttc - 1e-6] if 0.0 <= t < ttc)


@settings(max_examples=60, deadline=None)
@given(footprints, footprints, st.floats(-0.45, 0.45), st.floats(-0.45, 0.45), velocities_a,
       velocities_b, st.floats(0.01, 10.0))
# Already in each other; in contact along a whole edge at the start.
@example(a=(0.0, 0.0, 0.0, 2.0, 2.0), b=(0.0, 0.0, 0.0, 1.0, 1.0), along=0.0, across=0.0,
         va=(0.0, 0.0), vb=(0.0, 0.0), when=1.0)
@example(a=(0.0, 0.0, 0.0, 2.0, 2.0), b=(0.0, 0.0, 0.0, 1.0, 1.0), along=0.0, across=0.0,
         va=(0.0, 0.0), vb=(0.0, -1.5), when=1.0)
def test_approaching_rectangles_touch_at_the_time_to_collision_and_overlap_from_then_on(
        a: Footprint, b: Footprint, along: float, across: float, va: tuple[float, float],
        vb: tuple[float, float], when: float) -> None:
    """``b`` is placed so that its centre is inside ``a`` at ``when`` s, ``along`` and
    ``across`` fractions of ``a``'s length and width from ``a``'s centre. Translated convex
    shapes are in contact over one interval of time, and how deep they are in each other is
    concave over it: from first touching at the TTC they overlap, deeper and deeper, until
    ``when`` at least."""
    a_then = moved(a, va, when)
    c, s = math.cos(a[2]), math.sin(a[2])
    centre_then = (a_then[0] + along * a[3] * c - across * a[4] * s,
                   a_then[1] + along * a[3] * s + across * a[4] * c)
    b = (centre_then[0] - vb[0] * when, centre_then[1] - vb[1] * when, b[2], b[3], b[4])
    ttc = time_to_overlap(a, va, b, vb, 10.0)
    assert 0.0 <= ttc <= when
    assert footprint_distance(moved(a, va, ttc), moved(b, vb, ttc)) <= CONTACT_TOLERANCE
    # b's centre is at least 5 % of a's size inside a at ``when``, so by concavity at least
    # k/20 of that at the k-th twentieth of the way from the TTC: far beyond the tolerance.
    for k in range(1, 21):
        t = ttc + (when - ttc) * k / 20
        assert deeper_than_tolerance(moved(a, va, t), moved(b, vb, t))
    assert not any(deeper_than_tolerance(moved(a, va, t), moved(b, vb, t))
                   for t in [i * 0.01 for i in range(1001)] if t < ttc)


vehicle_rows = st.lists(st.tuples(
    st.sampled_from(["near", "far"]), st.floats(-40, 40), st.floats(-6, 6),
    st.sampled_from([90.0, 270.0, 45.0]), st.floats(0, 20), st.floats(3.5, 15), st.floats(1.5, 2.6)),
    max_size=8)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.tuples(st.floats(-3, 3), st.floats(-6, 2), st.floats(0, 6)), min_size=1,
                max_size=6), vehicle_rows)
# A bicycle at rest whose front touches the side of a car at rest (distance and TTC 0),
# then riding away from it; on the far lane a car coming its way.
@example(bikes=[(0.0, -1.775, 0.0), (0.0, -2.0, 3.0)],
         rows=[("near", 2.25, 0.0, 90.0, 0.0, 4.5, 1.8), ("far", 2.25, 0.0, 270.0, 8.0, 4.5, 1.8)])
def test_the_meters_shortcuts_never_change_the_minima(bikes: list[tuple[float, float, float]],
                                                      rows: list[tuple[str, float, float, float, float,
                                                                       float, float]]) -> None:
    """The bounding-circle shortcuts agree with computing every pair exactly."""
    meter = ProximityMeter(["near", "far"], 1.75, 0.6)
    best: dict[str, list[float]] = {"near": [math.inf, math.inf], "far": [math.inf, math.inf]}
    vehicles = [(f"v{i}", "car", lane, x, y, angle, speed, 0.0, length, width, True)
                for i, (lane, x, y, angle, speed, length, width) in enumerate(rows)]
    for step, (bx, by, bike_speed) in enumerate(bikes):
        bike: Footprint = (bx, by, math.pi / 2, 1.75, 0.6)
        meter.observe(step, bike, (0.0, bike_speed), vehicles)
        for _id, _type, lane, x, y, angle, speed, _pos, length, width, _read in vehicles:
            h = sumo_angle_to_heading(angle)
            car: Footprint = (x - 0.5 * length * math.cos(h), y - 0.5 * length * math.sin(h), h,
                              length, width)
            best[lane][0] = min(best[lane][0], footprint_distance(bike, car))
            best[lane][1] = min(best[lane][1], time_to_overlap(
                bike, (0.0, bike_speed), car, (speed * math.cos(h), speed * math.sin(h)), 10.0))
    for lane in ("near", "far"):
        assert meter.distance[lane].value == best[lane][0]
        assert meter.ttc[lane].value == best[lane][1]


def test_a_collision_is_the_closest_approach_and_a_clear_crossing_keeps_its_distance(
        tmp_path: Path) -> None:
    path = experiment_file(
        tmp_path,
        rider="{critical_gap: 0.5, reaction_time: 0.0, pedal_torque: 24.0, max_cadence_rpm: 80}",
        lanes="""      near: {lag: 2.5, gaps: [3.0], speed: 8.0}
      far: {lag: 20.0, gaps: [], speed: 8.0}""",
    )
    _loaded, result = run(path, tmp_path)
    near = result.summary["lanes"][0]
    assert result.summary["outcome"] == "collision"
    assert near["min_distance"] == {"value": 0.0, "t": result.summary["collision"]["t"],
                                    "vehicle": "near.001"}
    assert near["min_ttc"]["value"] == 0.0 and near["min_ttc"]["vehicle"] == "near.001"
    (tmp_path / "clear").mkdir()
    clear = experiment_file(
        tmp_path / "clear",
        rider="{critical_gap: 3.0, reaction_time: 0.0, pedal_torque: 60.0, max_cadence_rpm: 120}",
        lanes="""      near: {lag: 1.0, gaps: [6.0], speed: 8.0}
      far: {lag: 1.5, gaps: [6.0], speed: 8.0}""",
    )
    _loaded, result = run(clear, tmp_path / "clear")
    assert result.summary["outcome"] == "cleared"
    for lane in result.summary["lanes"]:
        assert lane["min_distance"]["value"] > 0.0
        assert lane["min_ttc"] is None or lane["min_ttc"]["value"] > 0.0
