"""The participant's camera as the built-in view sets it up: where a point of the world lands
on the screen.

The view looks from the eye along the rider's heading, rolled by the lean (a lean to the
right tilts the camera's up towards the rider's right), with a symmetric perspective whose
horizontal field of view is the display's ``hfov_deg``; the vertical one follows from the
window's aspect, ``2·atan(tan(hfov/2) / aspect)``. Pixels count from the top left corner.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass


@dataclass(frozen=True)
class Camera:
    """The eye [m], heading and lean [rad], horizontal field of view [deg] and the
    screen's size [px]."""

    eye: tuple[float, float, float]
    heading: float
    lean: float
    hfov_deg: float
    width: int
    height: int

    def project(self, point: Sequence[float]) -> tuple[float, float] | None:
        """The pixel (x, y) where ``point`` (x, y, z) [m] is drawn, or None behind the eye."""
        c, s = math.cos(self.heading), math.sin(self.heading)
        forward, right, up = (c, s, 0.0), (s, -c, 0.0), (0.0, 0.0, 1.0)
        cl, sl = math.cos(self.lean), math.sin(self.lean)
        rolled_right = tuple(r * cl - u * sl for r, u in zip(right, up, strict=True))
        rolled_up = tuple(u * cl + r * sl for r, u in zip(right, up, strict=True))
        d = [p - e for p, e in zip(point, self.eye, strict=True)]
        depth = sum(a * b for a, b in zip(d, forward, strict=True))
        if depth <= 0:
            return None
        across = sum(a * b for a, b in zip(d, rolled_right, strict=True))
        above = sum(a * b for a, b in zip(d, rolled_up, strict=True))
        tan_h = math.tan(math.radians(self.hfov_deg) / 2)
        tan_v = tan_h / (self.width / self.height)
        x_ndc, y_ndc = across / (depth * tan_h), above / (depth * tan_v)
        return (x_ndc + 1) / 2 * self.width, (1 - y_ndc) / 2 * self.height


Vector3 = tuple[float, float, float]


def _minus(a: Sequence[float], b: Sequence[float]) -> Vector3:
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def _dot(a: Sequence[float], b: Sequence[float]) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def world_corner(eye: Sequence[float], heading: float, corner: Sequence[float]) -> Vector3:
    """A fixed screen's corner in the world [m], from the rider frame the world message gives
    it in (x along the heading, y to the left, z up, from the road below the eye): the frame
    turns with the heading about (eye x, eye y, 0) and never leans."""
    c, s = math.cos(heading), math.sin(heading)
    x, y, z = corner
    return (eye[0] + c * x - s * y, eye[1] + s * x + c * y, z)


@dataclass(frozen=True)
class ScreenCamera:
    """The view through one fixed screen (the ``hank`` preset's walls and floor): the eye
    [m], the heading [rad] and the screen's bottom-left, bottom-right and top-left corners in
    the world [m] (:meth:`from_rider_frame` turns the world message's rider-frame corners into
    these), and the window's size [px]. The window shows the screen's rectangle exactly, its
    corners on the window's corners."""

    eye: Vector3
    heading: float
    bl: Vector3
    br: Vector3
    tl: Vector3
    width: int
    height: int

    @classmethod
    def from_rider_frame(cls, eye: Sequence[float], heading: float,
                         corners: dict[str, Sequence[float]], width: int,
                         height: int) -> ScreenCamera:
        """The camera for a screen whose ``corners`` ({"bl", "br", "tl"}) are in the rider
        frame, as in the world message's ``display.screens``."""
        bl, br, tl = (world_corner(eye, heading, corners[name]) for name in ("bl", "br", "tl"))
        return cls((eye[0], eye[1], eye[2]), heading, bl, br, tl, width, height)

    def project(self, point: Sequence[float]) -> tuple[float, float] | None:
        """The pixel (x, y) where the ray from the eye through ``point`` (x, y, z) [m] meets
        the screen's plane: u along br − bl, v along tl − bl, x = u·width,
        y = (1 − v)·height. None for a point behind the eye (on the side away from the
        screen) or on the plane through the eye parallel to the screen."""
        across, up = _minus(self.br, self.bl), _minus(self.tl, self.bl)
        normal = (across[1] * up[2] - across[2] * up[1], across[2] * up[0] - across[0] * up[2],
                  across[0] * up[1] - across[1] * up[0])
        ray = _minus(point, self.eye)
        towards = _dot(ray, normal)
        if towards == 0:
            return None
        reach = _dot(_minus(self.bl, self.eye), normal) / towards
        if reach <= 0:
            return None
        hit = tuple(e + reach * r for e, r in zip(self.eye, ray, strict=True))
        offset = _minus(hit, self.bl)
        u = _dot(offset, across) / _dot(across, across)
        v = _dot(offset, up) / _dot(up, up)
        return u * self.width, (1 - v) * self.height
