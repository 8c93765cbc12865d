"""The Foxglove layout for reviewing a trial file, built with the SDK's typed layout classes.

Three panels side by side: the 3-D replay (following frame ``bicycle``, showing
``/tf``, ``/scene`` and ``/scene/static``), a Plot of the bicycle's speed and the
rider's torques, and the Raw Messages of ``/trial/events``. bikesim ships the
generated file as ``bikesim/review/foxglove-layout.json``; import it in Foxglove
(Layouts → Import from file) and open a trial. Regenerate it with
``python -m bikesim.review.layout``.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import foxglove.layouts as fl

from bikesim.record.foxglove_scene import (
    BICYCLE_FRAME,
    SCENE_TOPIC,
    STATIC_SCENE_TOPIC,
    WORLD_FRAME,
)

SHIPPED_LAYOUT = Path(__file__).with_name("foxglove-layout.json")
"""The generated layout shipped with bikesim."""

TORQUE_AXIS = "torque"


def build_layout() -> fl.Layout:
    """The review layout (see the module's docstring)."""
    three_d = fl.ThreeDeePanel(
        title="Replay",
        config=fl.ThreeDeeConfig(
            follow_tf=BICYCLE_FRAME,
            fixed_frame=WORLD_FRAME,
            # Follow the bicycle's position and heading but keep the horizon level while it leans.
            follow_mode="follow-heading",
            # An oblique view from above, 15 m from the bicycle [m, deg from the vertical].
            camera_state=fl.ThreeDeeCameraState(distance=15.0, phi=55.0, perspective=True),
            # /tf needs no topic settings: the panel reads every FrameTransforms topic.
            topics={
                SCENE_TOPIC: fl.BaseRendererSceneUpdateTopicSettings(visible=True),
                STATIC_SCENE_TOPIC: fl.BaseRendererSceneUpdateTopicSettings(visible=True),
            },
            transforms={BICYCLE_FRAME: fl.BaseRendererLayerSettingsTransform(visible=True)},
            scene=fl.BaseRendererSceneSettings(
                background_color="#9fb8a0",  # grass around the asphalt
                transforms=fl.BaseRendererTransforms(show_label=False, axis_size=0.5),
            ),
        ),
    )
    plot = fl.PlotPanel(
        title="Speed and torques",
        config=fl.PlotConfig(
            paths=[
                fl.PlotSeries(value="/bike/state.speed", label="speed [m/s]", id="speed"),
                fl.PlotSeries(value="/rider/input.pedal_torque", label="pedal torque [N·m]",
                              id="pedal_torque", y_axis_id=TORQUE_AXIS),
                # A rider that steers a leaning bicycle logs this; otherwise it plots nothing.
                fl.PlotSeries(value="/rider/input.steer_torque", label="steer torque [N·m]",
                              id="steer_torque", y_axis_id=TORQUE_AXIS),
            ],
            y_axis_label="speed [m/s]",
            secondary_axes=[fl.PlotSecondaryAxis(id=TORQUE_AXIS, label="torque [N·m]")],
            show_legend=True,
            is_synced=True,
            x_axis_val="timestamp",
        ),
    )
    events = fl.RawMessagesPanel(
        title="Trial events",
        config=fl.RawMessagesConfig(topic_path="/trial/events", expansion="all"),
    )
    return fl.Layout(content=fl.SplitContainer(direction="row", items=[
        fl.SplitItem(proportion=2, content=three_d),
        fl.SplitItem(proportion=1, content=fl.SplitContainer(direction="column", items=[
            fl.SplitItem(proportion=1, content=plot),
            fl.SplitItem(proportion=1, content=events),
        ])),
    ]))


def layout_text() -> str:
    """The layout as it is shipped: the SDK's JSON, indented, with a final newline."""
    return json.dumps(json.loads(build_layout().to_json()), indent=2, ensure_ascii=False) + "\n"


def write_layout(path: Path = SHIPPED_LAYOUT) -> Path:
    """Write the review layout to ``path`` (a Foxglove layout JSON file); returns ``path``."""
    path.write_text(layout_text(), encoding="utf-8")
    return path


if __name__ == "__main__":
    sys.stdout.write(f"{write_layout()}\n")
