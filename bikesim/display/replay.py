"""``bikesim view``: what the participant saw in a trial, played again from its file.

A trial run with ``--view`` keeps its world message and every frame in its file
(``/display/world`` and ``/display/frame``, :mod:`bikesim.display.channels`); the replay
serves them through the same view server, at their own times (or faster or slower), so the
page shows the trial as the participant saw it.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from bikesim.display.channels import DISPLAY_FRAME, DISPLAY_WORLD
from bikesim.display.link import ViewServer
from bikesim.display.protocol import Message, encode, end_message
from bikesim.errors import InputError
from bikesim.record.mcap import read_trial


@dataclass(frozen=True)
class Recording:
    """A trial's world and frames, in the order they were sent, and its outcome."""

    world: Message
    frames: list[Message]
    outcome: str


def read_recording(path: Path) -> Recording:
    """The view of the trial file ``path``; bad input when it was run without one."""
    trial = read_trial(path, [DISPLAY_WORLD.topic, DISPLAY_FRAME.topic, "/trial/summary"])
    worlds = trial.messages.get(DISPLAY_WORLD.topic, [])
    if not worlds:
        raise InputError("this trial was run without --view: its file keeps no view to replay "
                         f"(no {DISPLAY_WORLD.topic})", file=path)
    summaries = trial.messages.get("/trial/summary", [])
    outcome = str(summaries[0][1].get("outcome", "aborted")) if summaries else "aborted"
    frames = [message for _, message in trial.messages.get(DISPLAY_FRAME.topic, [])]
    return Recording(worlds[0][1], frames, outcome)


def replay(path: Path, address: str, speed: float, *, ready: Callable[[str], Any],
           waiting: Callable[[], Any]) -> int:
    """Serve the view of trial ``path`` at ``[HOST:]PORT``: wait for a renderer to join
    (``ready(url)`` once the page can be opened, ``waiting()`` while none has), send the
    world, then each frame at its time divided by ``speed``, then the end. Returns the
    number of frames played."""
    if not speed > 0:
        raise InputError("must be > 0 (times real time)", field="--speed", value=speed,
                         has_value=True)
    recording = read_recording(path)
    with ViewServer(address, "--port") as server:
        ready(server.url)
        server.wait_for_renderer(waiting)
        server.send_control(recording.world)
        server.wait_for_world(recording.world.get("trial"))
        start = time.monotonic()
        first = recording.frames[0]["t"] if recording.frames else 0.0
        for frame in recording.frames:
            delay = start + (frame["t"] - first) / speed - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            server.send_frame(encode(frame))
            for _ in server.feedback():
                pass  # the renderers' reports: a replay measures nothing
        last_tick = recording.frames[-1]["tick"] if recording.frames else 0
        server.send_control(end_message(last_tick, recording.outcome))
    return len(recording.frames)
