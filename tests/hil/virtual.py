"""The virtual rig as the tests run it: `bikesim virtual-rig` in a process of its own."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from pathlib import Path

from bikesim.hil.virtual_rig import RigProcess, spawn

ROOT = Path(__file__).resolve().parents[2]
DEMO_REALTIME = ROOT / "experiments" / "demo-realtime.yaml"
PUSH_OFF = ROOT / "experiments" / "rigs" / "push-off.csv"

__all__ = ["DEMO_REALTIME", "PUSH_OFF", "RigProcess", "virtual_rig"]


@contextlib.contextmanager
def virtual_rig(folder: Path, *args: str) -> Iterator[RigProcess]:
    """The demo's virtual rig with ``args`` (faults, rider), on a free loopback port."""
    with spawn(folder, DEMO_REALTIME, *args) as rig:
        yield rig
