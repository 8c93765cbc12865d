"""The experiment's ``display:`` section: what the participant's view shows, on which screens,
and how often."""

from __future__ import annotations

from typing import Final, Literal

from pydantic import Field, ValidationInfo, field_validator, model_validator

from bikesim.foundation.model import StrictModel
from bikesim.foundation.streams import VEHICLE_TYPES, VehicleTypeName

MAX_RATE_HZ: Final = 144.0
"""The fastest display rate [Hz] the scene stream is sent at (a 144 Hz gaming monitor)."""

Point3 = tuple[float, float, float]

HANK_HALF_WIDTH: Final = 1.5
"""m from the eye to each wall of the ``hank`` preset's room (assumed: Powell, Stroh &
Thomas place the bicycle "at the center of three projection screens and a projection
floor" and give no dimensions)."""
HANK_SCREEN_HEIGHT: Final = 2.4
"""m; the walls' height in the ``hank`` preset (assumed, as :data:`HANK_HALF_WIDTH`)."""


def _hank_screens() -> dict[str, tuple[Point3, Point3, Point3]]:
    """(bottom left, bottom right, top left) corners of each screen of a three-walled room
    with a floor, in the rider frame: x forward, y left, z up, from the road below the eye
    [m]. Neighbouring screens share their corners, so their pictures meet at the edges."""
    w, h = HANK_HALF_WIDTH, HANK_SCREEN_HEIGHT
    return {
        "left": ((-w, w, 0.0), (w, w, 0.0), (-w, w, h)),
        "centre": ((w, w, 0.0), (w, -w, 0.0), (w, w, h)),
        "right": ((w, -w, 0.0), (-w, -w, 0.0), (w, -w, h)),
        "floor": ((-w, w, 0.0), (-w, -w, 0.0), (w, w, 0.0)),
    }


SCREEN_PRESETS: Final[dict[str, dict[str, tuple[Point3, Point3, Point3]]]] = {
    "single": {},
    "hank": _hank_screens(),
    "hmd": {},
}
"""Each preset's screens by name (``?screen=NAME`` in the view's address); ``single`` has one
window with a symmetric view of ``hfov_deg`` and no fixed screen; ``hmd`` has none either: a
headset's views come from its own optics."""


class SyncPatch(StrictModel):
    """A square in one corner of every screen that turns from black to white, or back, at
    every change of the trial's phase and every ``period_s`` [s] between, for a photodiode
    on the screen: the loop logs each flip (``sync_flip`` events), so a lab measures its
    display's true lag. size_px: its side [px]."""

    corner: Literal["bottom_left", "bottom_right", "top_left", "top_right"] = "bottom_left"
    size_px: int = Field(48, ge=8, le=512)
    period_s: float = Field(1.0, gt=0, le=60)


class DisplaySettings(StrictModel):
    """preset: the screens the view is drawn on (``single``: one window; ``hank``: the Iowa
    Hank simulator's three walls and floor, :data:`SCREEN_PRESETS`, each browser window
    one screen, ``?screen=left|centre|right|floor``, drawn with off-axis frusta so their
    edges meet; ``hmd``: a WebXR ``immersive-vr`` headset where the browser offers one,
    entered with the page's "Enter VR" button: the headset's ``local`` reference space is
    placed at the rider's eye and heading, and the headset adds the head's own turning and
    moving; where the browser offers none, the page says so and draws the ``single`` view);
    rate_hz: how often the loop sends a frame of the scene [Hz], rounded to a whole number
    of ticks (at a 1 ms step, 60 Hz is sent every 17 ms, 58.8 Hz: the world message and the
    trial summary give the rate used); hfov_deg: the ``single`` view's horizontal field of
    view [deg] (not with ``hmd``: a headset's optics set its own, and the page without a
    headset keeps the default); eye_height: the participant's eye above the road [m]
    (None: the motion platform's ``head_height`` when the experiment has a platform, else
    the rider figure's head centre, :data:`bikesim.record.foxglove_scene.HEAD_HEIGHT`);
    near and far: the nearest and farthest distance drawn [m]; max_extrapolation_s: how
    far past its newest frame the view moves the scene on [s]; sound: each vehicle's engine
    and tyre sound, on or off, for every type or per type (a type left out of the mapping
    is on); sync_patch: the photodiode patch, if any (not with ``hmd``: the patch is drawn
    on the page, which a headset does not show)."""

    preset: Literal["single", "hank", "hmd"] = "single"
    rate_hz: float = Field(60.0, gt=0, le=MAX_RATE_HZ)
    hfov_deg: float = Field(90.0, gt=0, lt=180)
    eye_height: float | None = Field(None, gt=0, le=3)
    # A depth buffer spreads its precision over far/near: past these bounds the road and
    # the vehicles on it would flicker into each other.
    near: float = Field(0.1, ge=0.01)
    far: float = Field(2000.0, gt=0, le=100_000)
    max_extrapolation_s: float = Field(0.05, ge=0, le=0.5)
    sound: bool | dict[VehicleTypeName, bool] = True
    sync_patch: SyncPatch | None = None

    @field_validator("hfov_deg")
    @classmethod
    def _hfov_not_for_a_headset(cls, value: float, info: ValidationInfo) -> float:
        if info.data.get("preset") == "hmd":
            raise ValueError("a headset's own optics set its field of view; leave hfov_deg out "
                             "with preset hmd")
        return value

    @field_validator("sync_patch")
    @classmethod
    def _patch_not_for_a_headset(cls, value: SyncPatch | None,
                                 info: ValidationInfo) -> SyncPatch | None:
        if value is not None and info.data.get("preset") == "hmd":
            raise ValueError("the patch is drawn on the page, which a headset does not show; "
                             "leave sync_patch out with preset hmd")
        return value

    @model_validator(mode="after")
    def _near_before_far(self) -> DisplaySettings:
        if not self.far > self.near:
            raise ValueError(f"far ({self.far:g} m) must be beyond near ({self.near:g} m)")
        return self

    def sound_by_type(self) -> dict[str, bool]:
        """Whether each known vehicle type sounds."""
        if isinstance(self.sound, bool):
            return {name: self.sound for name in VEHICLE_TYPES}
        return {name: self.sound.get(name, True) for name in VEHICLE_TYPES}
