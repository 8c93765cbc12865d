"""The shipped Foxglove layout is the one bikesim generates, and shows the replay's topics."""

from __future__ import annotations

import fnmatch
import json
import tomllib
from pathlib import Path
from typing import Any

from bikesim.record import foxglove_jsonschema
from bikesim.review.layout import SHIPPED_LAYOUT, write_layout
from tests.conftest import ROOT


def panels(node: dict[str, Any]) -> list[dict[str, Any]]:
    if node.get("type") == "panel":
        return [node]
    return [panel for item in node["items"] for panel in panels(item["content"])]


def test_the_shipped_layout_is_the_generated_one(tmp_path: Path) -> None:
    generated = write_layout(tmp_path / "layout.json")
    assert generated.read_text(encoding="utf-8") == SHIPPED_LAYOUT.read_text(encoding="utf-8")


def test_the_layout_replays_the_bicycle_plots_its_inputs_and_lists_the_events() -> None:
    layout = json.loads(SHIPPED_LAYOUT.read_text(encoding="utf-8"))
    assert layout["version"] == 1
    by_type = {panel["panelType"]: panel["config"] for panel in panels(layout["content"])}
    assert set(by_type) == {"ThreeDee", "Plot", "RawMessages"}
    three_d = by_type["ThreeDee"]
    assert (three_d["followTf"], three_d["fixedFrame"]) == ("bicycle", "world")
    assert {"/scene", "/scene/static"} <= {topic for topic, settings in three_d["topics"].items()
                                           if settings["visible"]}
    plotted = {series["value"]: series for series in by_type["Plot"]["paths"]}
    assert set(plotted) == {"/bike/state.speed", "/rider/input.pedal_torque",
                            "/rider/input.steer_torque"}
    # Torques [N·m] on their own axis beside the speed [m/s].
    (axis,) = by_type["Plot"]["secondaryAxes"]
    assert plotted["/rider/input.pedal_torque"]["yAxisId"] == axis["id"]
    assert "yAxisId" not in plotted["/bike/state.speed"]
    assert by_type["RawMessages"]["topicPath"] == "/trial/events"


def test_the_layout_and_the_schemas_are_package_data() -> None:
    settings = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    patterns = settings["tool"]["setuptools"]["package-data"]["bikesim"]
    package = ROOT / "bikesim"
    shipped = [SHIPPED_LAYOUT, *(foxglove_jsonschema.SCHEMA_FOLDER / f"{name}.json"
                                 for name in foxglove_jsonschema.SHIPPED)]
    for path in shipped:
        assert path.is_file()
        relative = path.relative_to(package).as_posix()
        assert any(fnmatch.fnmatch(relative, pattern) for pattern in patterns), relative
