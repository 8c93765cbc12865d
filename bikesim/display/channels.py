"""What a trial file keeps of the participant's view: the world and every frame as the loop
sent them, byte for byte (``bikesim view`` replays them), and the view's timing at the
logging rate."""

from __future__ import annotations

from typing import Final

from bikesim.record.channels import ChannelSpec, object_schema

DISPLAY_WORLD: Final = ChannelSpec("/display/world", "bikesim.scene.World", object_schema(
    "bikesim.scene.World", {
        "type": {"const": "world"},
        "version": {"type": "integer", "description": "the scene protocol's version"},
    }, additional=True) | {"description": "the scene protocol's world message of the trial, as "
                                           "sent to the view (docs/scene-protocol.md)"})
DISPLAY_FRAME: Final = ChannelSpec("/display/frame", "bikesim.scene.Frame", object_schema(
    "bikesim.scene.Frame", {
        "type": {"const": "frame"},
        "seq": {"type": "integer", "minimum": 0},
        "tick": {"type": "integer", "minimum": 0},
        "t": {"type": "number", "description": "[s] since the trial started"},
    }, additional=True) | {"description": "each frame of the scene protocol as sent to the view, "
                                           "also when the view server did not take it"})
DISPLAY_TIMING: Final = ChannelSpec("/display/timing", "bikesim.DisplayTiming", object_schema(
    "bikesim.DisplayTiming", {
        "frames_sent": {"type": "integer", "minimum": 0, "description": "since the trial started"},
        "frames_dropped": {"type": "integer", "minimum": 0,
                           "description": "not taken by the view server, since the trial started"},
        "frames_drawn": {"type": "integer", "minimum": 0,
                         "description": "reported drawn by a renderer, since the trial started"},
        "latency_ms": {"type": ["number", "null"],
                       "description": "the newest drawn frame's latency from the loop to the "
                                      "screen [ms], measured by the renderer's report"},
    }))
