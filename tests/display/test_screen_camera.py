"""The camera model of a fixed screen: the ray from the eye through a point, met with the
screen's plane, in the screen's pixels. Each expected pixel below is worked by hand from the
``hank`` preset's room: walls 1.5 m from the eye, 3.0 m wide and 2.4 m high."""

from __future__ import annotations

import math

import pytest

from bikesim.display.camera import ScreenCamera, world_corner
from bikesim.display.settings import SCREEN_PRESETS

WIDTH, HEIGHT = 750, 600  # px: the walls' 3.0 × 2.4 m at 250 px per metre


def _camera(screen: str, eye: tuple[float, float, float] = (0.0, 0.0, 1.2),
            heading: float = 0.0) -> ScreenCamera:
    corners = dict(zip(("bl", "br", "tl"), SCREEN_PRESETS["hank"][screen], strict=True))
    return ScreenCamera.from_rider_frame(eye, heading, corners, WIDTH, HEIGHT)


def test_a_rider_frame_corner_turns_with_the_heading_about_the_road_below_the_eye() -> None:
    # Heading north: the rider's forward is +y, their left is −x.
    corner = world_corner((10.0, 20.0, 1.2), math.pi / 2, (1.5, 1.5, 0.0))
    assert corner == pytest.approx((10.0 - 1.5, 20.0 + 1.5, 0.0))
    assert world_corner((10.0, 20.0, 1.2), math.pi / 2, (1.5, 1.5, 2.4))[2] == 2.4


def test_the_centre_screen_puts_a_point_at_eye_height_dead_ahead_in_its_middle() -> None:
    camera = _camera("centre")
    # (3, 0, 1.2) meets the wall x = 1.5 at (1.5, 0, 1.2): half-way across, half-way up.
    assert camera.project((3.0, 0.0, 1.2)) == pytest.approx((375.0, 300.0))
    # (3, 3, 0) meets it at (1.5, 1.5, 0.6): the left edge, a quarter of the way up.
    assert camera.project((3.0, 3.0, 0.0)) == pytest.approx((0.0, 450.0))
    assert camera.project((-3.0, 0.0, 1.2)) is None  # behind the eye
    assert camera.project((0.0, 5.0, 1.2)) is None  # level with the eye, beside it


def test_the_centre_screen_turns_with_the_heading() -> None:
    camera = _camera("centre", eye=(10.0, 20.0, 1.2), heading=math.pi / 2)
    # Heading north the wall is y = 21.5, from x = 8.5 (left) to 11.5. The ray from the eye
    # to (11, 23, 2.4) meets it half-way, at (10.5, 21.5, 1.8): u = 2/3, v = 0.75.
    assert camera.project((11.0, 23.0, 2.4)) == pytest.approx((500.0, 150.0))


def test_the_left_and_floor_screens() -> None:
    # The left wall y = 1.5 runs from x = −1.5 (its left) to 1.5: (0, 3, 1.2) meets it at
    # (0, 1.5, 1.2), its middle.
    assert _camera("left").project((0.0, 3.0, 1.2)) == pytest.approx((375.0, 300.0))
    # The floor's bottom edge is behind the eye and its top edge ahead: a point of the road
    # 1 m ahead and 1 m to the right is at u = v = 2.5 / 3.
    floor = _camera("floor")
    assert floor.project((1.0, -1.0, 0.0)) == pytest.approx((625.0, 100.0))
    assert floor.project((0.0, 0.0, 3.0)) is None  # above the eye: away from the floor


def test_neighbouring_screens_meet_at_their_shared_edge() -> None:
    """A point on the line where the left wall meets the centre one lands on the left's
    right edge and on the centre's left edge, at the same height."""
    point = (6.0, 6.0, 0.7)
    left, centre = _camera("left").project(point), _camera("centre").project(point)
    assert left is not None and centre is not None
    assert left[0] == pytest.approx(WIDTH) and centre[0] == pytest.approx(0.0)
    assert left[1] == pytest.approx(centre[1])
