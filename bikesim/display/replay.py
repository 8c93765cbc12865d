"""``bikesim view``: what the participant saw in a trial, played again from its file.

A trial run with ``--view`` keeps its world message and every frame in its file
(``/display/world`` and ``/display/frame``, :mod:`bikesim.display.channels`); the replay
serves them through the same view server, at their own times (or faster or slower), so the
page shows the trial as the participant saw it. The page's replay controls (play, pause, a
timeline to seek on, the speed) come back as ``replay_control`` messages, and the replay
tells the page where it is with ``replay`` messages (docs/scene-protocol.md).
"""

from __future__ import annotations

import bisect
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final, TypeGuard

from bikesim.display.channels import DISPLAY_FRAME, DISPLAY_WORLD
from bikesim.display.link import ViewServer
from bikesim.display.protocol import Message, encode, end_message, replay_message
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


POLL_S: Final = 0.01
"""How often a replay that has no frame due looks for the page's controls [s]."""


@dataclass
class Playback:
    """Where a replay is in its recording and how it plays: the frames ``times`` [s], the
    next frame to send, and the clock that says when it is due. A recorded time ``t`` is due
    at the wall time ``anchor_wall + (t - anchor_t) / speed`` [s, monotonic]."""

    times: list[float]
    speed: float
    playing: bool = True
    next_index: int = 0
    anchor_wall: float = 0.0
    anchor_t: float = 0.0
    sent: int = 0
    touched: bool = False
    """Whether the page's controls were used: the replay then stays open at its end."""

    def start(self, now: float) -> None:
        self.anchor_wall, self.anchor_t = now, self.times[0] if self.times else 0.0

    def shown_t(self) -> float:
        """The time of the last frame sent [s] (the first, before any)."""
        return self.times[max(0, self.next_index - 1)] if self.times else 0.0

    def due_in(self, now: float) -> float:
        """How long until the next frame is due [s] (≤ 0: now)."""
        return self.anchor_wall + (self.times[self.next_index] - self.anchor_t) / self.speed - now

    def control(self, message: Message, now: float) -> bool:
        """Apply a ``replay_control`` from the page; whether it asked for a frame at once
        (a seek, or play from the end). A value out of range is ignored."""
        self.touched = True
        seek = message.get("seek")
        speed = message.get("speed")
        playing = message.get("playing")
        if _number(speed) and speed > 0:
            if self.playing:  # carry on from where the clock is, at the new speed
                self.anchor_t += (now - self.anchor_wall) * self.speed
                self.anchor_wall = now
            self.speed = float(speed)
        jump = False
        if _number(seek) and self.times:  # the frame on show then: the last at or before it
            self.next_index = max(0, bisect.bisect_right(self.times, seek) - 1)
            jump = True
        toggled = isinstance(playing, bool) and playing != self.playing
        if toggled:
            self.playing = bool(playing)
            if self.playing and self.times and self.next_index >= len(self.times):
                self.next_index, jump = 0, True  # play at the end starts again
        if jump or toggled:
            # The frame to show next is due now; the ones after it at their times from it.
            self.anchor_wall = now
            self.anchor_t = self.times[self.next_index] if jump else self.shown_t()
        return jump


def _number(value: object) -> TypeGuard[int | float]:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


@dataclass(frozen=True)
class Played:
    """How a replay ended: the frames it sent, and whether the operator closed it."""

    frames: int
    closed: bool


def replay(path: Path, address: str, speed: float, *, ready: Callable[[str], Any],
           waiting: Callable[[], Any]) -> Played:
    """Serve the view of trial ``path`` at ``[HOST:]PORT``: wait for a renderer to join
    (``ready(url)`` once the page can be opened, ``waiting()`` while none has), send the
    world, then each frame at its time divided by ``speed``, following the page's controls
    (play, pause, seek, speed). Untouched, it sends the end after the last frame and
    returns; once the controls were used it stays paused at the end, until the operator
    closes it (Ctrl-C)."""
    if not speed > 0:
        raise InputError("must be > 0 (times real time)", field="--speed", value=speed,
                         has_value=True)
    recording = read_recording(path)
    playback = Playback([frame["t"] for frame in recording.frames], speed)
    with ViewServer(address, "--port") as server:
        ready(server.url)
        try:
            server.wait_for_renderer(waiting)
            server.send_control(recording.world)
            server.wait_for_world(recording.world.get("trial"))
            _play(server, recording, playback)
        except KeyboardInterrupt:  # the operator closed it: nothing to save, nothing lost
            return Played(playback.sent, closed=True)
        last_tick = recording.frames[-1]["tick"] if recording.frames else 0
        server.send_control(end_message(last_tick, recording.outcome))
    return Played(playback.sent, closed=False)


def _play(server: ViewServer, recording: Recording, playback: Playback) -> None:
    """Send the frames as ``playback`` has them due, until the last one when the controls
    were never used (else until interrupted)."""
    frames = recording.frames
    duration = playback.times[-1] if frames else 0.0

    def tell() -> None:
        server.send_control(replay_message(t=playback.shown_t(), duration=duration,
                                           playing=playback.playing, speed=playback.speed))

    def send_next() -> None:
        server.send_frame(encode(frames[playback.next_index]))
        playback.next_index += 1
        playback.sent += 1

    tell()
    playback.start(time.monotonic())
    while True:
        for message in server.feedback():
            kind = message.get("type")
            if kind == "replay_control":
                if playback.control(message, time.monotonic()) and frames:
                    send_next()
                tell()
            elif kind == "world_ready" and playback.next_index > 0:
                # A page that joined late has the street and no frame while paused.
                server.send_frame(encode(frames[playback.next_index - 1]))
        if playback.playing and playback.next_index >= len(frames):
            if not playback.touched:
                return
            playback.playing = False  # stay at the end, paused
            tell()
        if playback.playing and playback.due_in(time.monotonic()) <= 0:
            send_next()
            continue
        wait = playback.due_in(time.monotonic()) if playback.playing else POLL_S
        time.sleep(min(POLL_S, max(0.0, wait)))
