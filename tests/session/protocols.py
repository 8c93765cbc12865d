"""Experiments with a protocol for the session tests: the real-time demo (its bicycle, rig,
platform and 1 kHz clock) with its listed trial turned into a protocol's stream."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import yaml

from tests.hil.virtual import DEMO_REALTIME, ROOT

DEMO_STREAM = {"lanes": {"near": {"lag": 1.0, "gaps": [6.0, 2.0], "speed": 11.2},
                         "far": {"lag": 1.5, "gaps": [7.0, 2.0], "speed": 11.2}}}
"""The demo's own trial."""


def protocol_experiment(folder: Path, protocol: dict[str, Any], name: str = "experiment.yaml",
                        **changes: Any) -> Path:
    """The real-time demo with ``protocol`` instead of its listed trial (and any other
    top-level ``changes``), written into ``folder``."""
    experiment = yaml.safe_load(DEMO_REALTIME.read_text())
    del experiment["trials"]
    experiment["traffic"]["scenario"] = str(ROOT / experiment["traffic"]["scenario"])
    experiment["protocol"] = {"stream": DEMO_STREAM, **protocol}
    experiment["output"]["folder"] = str(folder / "runs")
    experiment.update(changes)
    path = folder / name
    path.write_text(json.dumps(experiment, indent=1))  # JSON is YAML
    return path
