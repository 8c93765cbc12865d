"""The one module that speaks to Lab Streaming Layer (LSL, through pylsl and the liblsl its
wheel carries): the session's two outlets and LSL's clock.

Labs record gaze, EEG and video beside the simulator with LabRecorder, which puts every
stream on LSL's clock. A session opens :class:`LabOutlets` once, before anything is written:
``bikesim-events`` (irregular string markers, one JSON object each) and ``bikesim-state``
(float channels at the log rate, :data:`STATE_CHANNELS`). A push never waits: liblsl copies
the sample into the outlet's buffer and its own threads send it, dropping the oldest samples
of a consumer that falls too far behind (:data:`BUFFER_S`).

liblsl reads its settings from an ``lsl_api.cfg`` (the ``LSLAPICFG`` environment variable
names one); ports it cannot bind there make :func:`open_outlets` refuse, as bad input.
"""

from __future__ import annotations

import functools
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final

STATE_CHANNELS: Final = (
    ("x", "m"), ("y", "m"), ("speed", "m/s"), ("heading", "rad"), ("lean", "rad"),
    ("pedal_torque", "N·m"), ("nearest_distance", "m"), ("nearest_ttc", "s"))
"""``bikesim-state``'s channels and their units: the ridden vehicle's position in the
scenario's frame, speed, heading (0 = +x, counter-clockwise) and lean, the pedal torque the
vehicle is driven by, and the shortest footprint distance and time-to-collision to any
vehicle (:mod:`bikesim.traffic.proximity`); NaN where there is none (no lean on an upright
vehicle, no pedal on a motorcycle, no vehicle, no collision course within the horizon)."""

EVENTS_STREAM: Final = "bikesim-events"
STATE_STREAM: Final = "bikesim-state"
BUFFER_S: Final = 60
"""What an outlet keeps for a consumer that falls behind, before dropping the oldest:
``bikesim-state``'s last 60 s, ``bikesim-events``' last 6000 markers (liblsl counts an
irregular stream's buffer in hundreds of samples)."""


class LslUnavailable(Exception):
    """LSL cannot start here: liblsl did not load, or an outlet could not be opened."""


QUIET_CONFIG: Final = "[log]\nlevel = -3\n"
"""liblsl's settings where the lab has none: its defaults, but logging only what is fatal
(it logs to the terminal, where the operator reads bikesim's lines)."""


def config_files() -> list[Path]:
    """Where liblsl looks for its ``lsl_api.cfg``, in its order (``LSLAPICFG`` first)."""
    named = os.environ.get("LSLAPICFG")
    return [*([Path(named)] if named else []), Path("lsl_api.cfg"),
            Path.home() / "lsl_api" / "lsl_api.cfg", Path("/etc/lsl_api/lsl_api.cfg")]


@functools.cache
def _pylsl() -> Any:
    """pylsl, imported when first needed (importing it loads liblsl), with the lab's own
    ``lsl_api.cfg`` if it has one, else :data:`QUIET_CONFIG`."""
    try:
        import pylsl

        if not any(path.is_file() for path in config_files()):
            pylsl.set_config_content(QUIET_CONFIG)
    except Exception as exc:  # pylsl signals a missing or broken liblsl with several types
        raise LslUnavailable(f"liblsl did not load ({type(exc).__name__}: {exc})") from None
    return pylsl


def lsl_clock() -> float:
    """LSL's clock now [s] (liblsl's ``local_clock``, the clock LabRecorder stamps with)."""
    return float(_pylsl().local_clock())


@dataclass
class LabOutlets:
    """The session's two outlets, open until :meth:`close`; see the module."""

    events: Any
    state: Any

    def push_marker(self, text: str, stamp: float) -> None:
        """One marker on ``bikesim-events``, stamped ``stamp`` [s] on LSL's clock."""
        self.events.push_sample([text], stamp)

    def push_state(self, values: Sequence[float], stamp: float) -> None:
        """One sample of :data:`STATE_CHANNELS` on ``bikesim-state`` at ``stamp`` [s]."""
        self.state.push_sample(list(values), stamp)

    def close(self) -> None:
        """Close both outlets: their consumers see the streams end."""
        self.events = self.state = None


def open_outlets(source_id: str, rate_hz: float) -> LabOutlets:
    """Open ``bikesim-events`` and ``bikesim-state`` (nominal rate ``rate_hz`` [Hz]), both
    with ``source_id`` (the experiment and participant: a recorder that loses a stream finds
    it again by it). :class:`LslUnavailable` when liblsl does not load or an outlet cannot be
    opened (no port free in its configured range, say)."""
    pylsl = _pylsl()
    try:
        events_info = pylsl.StreamInfo(EVENTS_STREAM, "Markers", 1, pylsl.IRREGULAR_RATE,
                                       pylsl.cf_string, f"{source_id}/events")
        state_info = pylsl.StreamInfo(STATE_STREAM, "bikesim-state", len(STATE_CHANNELS), rate_hz,
                                      pylsl.cf_double64, f"{source_id}/state")
        channels = state_info.desc().append_child("channels")
        for label, unit in STATE_CHANNELS:
            channel = channels.append_child("channel")
            channel.append_child_value("label", label)
            channel.append_child_value("unit", unit)
        events = pylsl.StreamOutlet(events_info, 0, BUFFER_S)
        state = pylsl.StreamOutlet(state_info, 0, BUFFER_S)
    except Exception as exc:  # liblsl reports a failed outlet as a RuntimeError or others
        raise LslUnavailable(f"an outlet could not be opened ({type(exc).__name__}: {exc})") from None
    return LabOutlets(events, state)


def nan_if_none(value: float | None) -> float:
    """A channel's value, NaN where there is none (LSL's float channels have no null)."""
    return math.nan if value is None or not math.isfinite(value) else value
