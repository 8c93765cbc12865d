"""Shared test helpers: project paths and running the real ``bikesim`` command."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DEMO = ROOT / "experiments" / "demo.yaml"
TWO_LANE_STREET = ROOT / "traffic" / "two-lane-street"


@dataclass(frozen=True)
class CliResult:
    returncode: int
    stdout: str
    stderr: str


def ctrl_c_interrupts() -> None:
    """A child's ``preexec_fn``: SIGINT acts as the operator's Ctrl-C in it even when the
    tests were started with SIGINT ignored, as a shell's background jobs are. An ignored
    SIGINT is inherited across exec, and Python then installs no KeyboardInterrupt
    handler, so a signal meant as Ctrl-C would do nothing."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def run_cli(*args: str | Path, cwd: Path | None = None, timeout: float = 300,
            columns: int = 200) -> CliResult:
    """Run ``bikesim ARGS`` in a fresh interpreter, as a user would, on a terminal
    ``columns`` wide (a test that reads whole table rows back wants them unwrapped)."""
    env = dict(os.environ, COLUMNS=str(columns))
    done = subprocess.run(
        [sys.executable, "-m", "bikesim", *map(str, args)],
        cwd=cwd or ROOT, capture_output=True, text=True, timeout=timeout, env=env, check=False,
    )
    return CliResult(done.returncode, done.stdout, done.stderr)


@pytest.fixture(scope="session")
def demo_path() -> Path:
    return DEMO
