"""The scene protocol's messages (docs/scene-protocol.md): pure functions, no I/O."""

from __future__ import annotations

from typing import Any, Final

import orjson

PROTOCOL: Final = "bikesim.scene"
VERSION: Final = 1
"""The scene protocol's version; a renderer that asks for another is refused."""

MAX_DATAGRAM: Final = 65_507
"""The largest UDP payload over IPv4 [bytes]: a frame must fit in one datagram."""

Message = dict[str, Any]


def encode(message: Message) -> bytes:
    """A message as the UTF-8 JSON text the protocol sends (floats as they are)."""
    return orjson.dumps(message)


def decode(data: bytes | str) -> Message:
    """A message from its JSON text; raises ValueError when it is not a JSON object with a
    ``type``."""
    message = orjson.loads(data)
    if not isinstance(message, dict) or not isinstance(message.get("type"), str):
        raise ValueError("a scene message is a JSON object with a type")
    return message


def end_message(tick: int, outcome: str) -> Message:
    return {"type": "end", "version": VERSION, "tick": tick, "outcome": outcome}


def rest_message(seconds_left: float | None, message: str | None) -> Message:
    """Between trials: the participant rests. ``seconds_left`` [s] until the next trial
    (None: until the operator's Go), ``message``: the protocol's text (None: the view's own,
    a countdown or "Please wait")."""
    return {"type": "rest", "version": VERSION, "seconds_left": seconds_left, "message": message}


def replay_message(*, t: float, duration: float, playing: bool, speed: float) -> Message:
    """A replay's playback state (``bikesim view`` only; a live run never sends one): the
    frame shown is at ``t`` [s] of a trial ``duration`` [s] long, played at ``speed`` times
    real time when ``playing``."""
    return {"type": "replay", "version": VERSION, "t": t, "duration": duration,
            "playing": playing, "speed": speed}


OPERATOR_COMMANDS: Final = ("go", "pause_after_trial", "resume", "abort_trial", "end_session",
                            "note")
"""What the operator's console can ask the session for (docs/scene-protocol.md, "Console")."""

MAX_NOTE_CHARS: Final = 2000
"""The longest operator's note the console server forwards [characters]."""

TOKEN_ENV: Final = "BIKESIM_VIEW_TOKEN"
"""The environment variable that hands the view server its session token (never its command
line, which any user of the machine can read)."""

STATUS_PREFIX: Final = b'{"type":"status"'
"""How a ``status`` datagram from the loop starts: the view server tells it from a frame by
these bytes alone, without decoding every frame."""


def status_message(**fields: Any) -> Message:
    """A ``status`` message for the consoles; ``type`` comes first, so that its encoding
    starts with :data:`STATUS_PREFIX`."""
    return {"type": "status", "version": VERSION, **fields}
