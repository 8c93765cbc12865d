"""The experiment's ``display:`` section: what the participant's view shows, and how often."""

from __future__ import annotations

from typing import Literal

from pydantic import Field, model_validator

from bikesim.foundation.model import StrictModel

MAX_RATE_HZ = 144.0
"""The fastest display rate [Hz] the scene stream is sent at (a 144 Hz gaming monitor)."""


class DisplaySettings(StrictModel):
    """preset: the screens the view is drawn on (``single``: one window, one screen);
    rate_hz: how often the loop sends a frame of the scene [Hz], rounded to a whole number of
    ticks (at a 1 ms step, 60 Hz is sent every 17 ms, 58.8 Hz: the world message and the
    trial summary give the rate used); hfov_deg: the view's horizontal field of view [deg];
    eye_height: the participant's eye above the road [m] (None: the rider figure's head
    centre, :data:`bikesim.record.foxglove_scene.HEAD_HEIGHT`); near and far: the nearest
    and farthest distance drawn [m]."""

    preset: Literal["single"] = "single"
    rate_hz: float = Field(60.0, gt=0, le=MAX_RATE_HZ)
    hfov_deg: float = Field(90.0, gt=0, lt=180)
    eye_height: float | None = Field(None, gt=0, le=3)
    near: float = Field(0.1, gt=0)
    far: float = Field(2000.0, gt=0)

    @model_validator(mode="after")
    def _near_before_far(self) -> DisplaySettings:
        if not self.far > self.near:
            raise ValueError(f"far ({self.far:g} m) must be beyond near ({self.near:g} m)")
        return self
