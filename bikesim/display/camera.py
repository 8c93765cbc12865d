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
