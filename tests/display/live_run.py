"""A real ``bikesim run … --view`` in a process of its own, with the address it serves."""

from __future__ import annotations

import contextlib
import os
import re
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import orjson
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect

from bikesim.display.protocol import PROTOCOL, VERSION
from tests.conftest import ROOT, TWO_LANE_STREET, ctrl_c_interrupts

ARRIVAL_S = 2.0
"""When the first car's front reaches the near lane's conflict point [s] (the design's lag)."""


def one_trial_experiment(folder: Path) -> Path:
    """A seven-second trial: one car in each lane, arriving at 2 and 2.5 s; the rider waits
    for both and crosses behind them."""
    path = folder / "viewed.yaml"
    path.write_text(f"""
name: viewed
seed: 7
traffic: {{scenario: "{TWO_LANE_STREET}"}}
bicycle: {{preset: Hank24in, rider_mass: 40.0, bike_mass: 12.0, gear_ratio: 2.0}}
rider: {{critical_gap: 3.5, reaction_time: 0.6, pedal_torque: 40.0, max_cadence_rpm: 80}}
trials:
  - timeout: 20
    lanes:
      near: {{lag: {ARRIVAL_S}, gaps: [], speed: 11.2}}
      far: {{lag: 2.5, gaps: [], speed: 11.2}}
""")
    return path


@dataclass
class LiveRun:
    process: subprocess.Popen[str]
    url: str
    stderr: list[str] = field(default_factory=list)

    def server_pid(self) -> int:
        """The view server's process: the run's child running bikesim.display.server."""
        children = Path(f"/proc/{self.process.pid}/task/{self.process.pid}/children")
        for pid in children.read_text().split():
            if b"bikesim.display.server" in Path(f"/proc/{pid}/cmdline").read_bytes():
                return int(pid)
        raise AssertionError("no view server among the run's children")

    def wait(self, timeout: float = 120.0) -> int:
        return self.process.wait(timeout=timeout)


@contextmanager
def live_run(experiment: Path, out: Path, *options: str, serve: str = "--view") -> Iterator[LiveRun]:
    """``bikesim run EXPERIMENT --out OUT --view 127.0.0.1:0 OPTIONS``, once it serves (its
    first trial starts when a renderer has joined); ``serve="--console"``: the console
    alone, whose address is then :attr:`LiveRun.url`. Its stdin is empty, so the operator's
    terminal keys are never read from the terminal running the tests."""
    shown = "participant's view at" if serve == "--view" else "operator's console at"
    process = subprocess.Popen(
        [sys.executable, "-m", "bikesim", "run", str(experiment), "--out", str(out),
         serve, "127.0.0.1:0", *options],
        cwd=ROOT, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
        text=True, env=dict(os.environ, COLUMNS="200"))
    lines: list[str] = []
    found = threading.Event()

    def read_stderr() -> None:
        assert process.stderr is not None
        for line in process.stderr:
            lines.append(line)
            if shown in line:
                found.set()

    reader = threading.Thread(target=read_stderr, daemon=True)
    reader.start()
    threading.Thread(target=lambda: process.stdout.read() if process.stdout else None,
                     daemon=True).start()
    try:
        deadline = time.monotonic() + 60.0
        while not found.wait(0.1):
            if process.poll() is not None or time.monotonic() > deadline:
                raise AssertionError(f"the run did not serve {serve}: {''.join(lines)}")
        match = re.search(shown + r" (\S+)", "".join(lines))
        assert match is not None
        yield LiveRun(process, match.group(1), lines)
    finally:
        if process.poll() is None:
            process.kill()
        process.wait()


@contextmanager
def replaying(trial: Path, *options: str) -> Iterator[tuple[subprocess.Popen[str], str]]:
    """``bikesim view TRIAL --port 127.0.0.1:0 OPTIONS``, with the address it serves once it
    does; it is killed at the end if it is still running."""
    process = subprocess.Popen(
        [sys.executable, "-m", "bikesim", "view", str(trial), "--port", "127.0.0.1:0", *options],
        cwd=ROOT, text=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
        env=dict(os.environ, COLUMNS="200"), preexec_fn=ctrl_c_interrupts)  # closed by Ctrl-C
    try:
        assert process.stdout is not None
        first = process.stdout.readline()
        match = re.search(r"at (http://\S+/view)", first)
        assert match is not None, first
        yield process, match.group(1)
    finally:
        if process.poll() is None:
            process.kill()
        process.wait()


SEEK_SCRIPT = """(t) => {
    const timeline = document.getElementById("replay-timeline");
    timeline.value = String(t);
    timeline.dispatchEvent(new Event("input"));
    timeline.dispatchEvent(new Event("change"));
}"""
"""A replay page's timeline moved to ``t`` [s] (the argument), as a drag of it that ends there."""


class Subscriber:
    """A renderer that keeps every message it is sent, until the trial's end; it has nothing
    to build, so it reports each world ready at once."""

    def __init__(self, url: str) -> None:
        self.messages: list[dict[str, Any]] = []
        self.raw: dict[int, bytes] = {}
        self.scene = re.sub(r"^http://([^/]+)/view$", r"ws://\1/scene", url)
        self.subscribed = threading.Event()
        self.thread = threading.Thread(target=self._read, daemon=True)
        self.thread.start()
        assert self.subscribed.wait(30), "could not subscribe"

    def _read(self) -> None:
        with contextlib.suppress(ConnectionClosed), connect(self.scene) as connection:
            connection.send(orjson.dumps({"type": "subscribe", "protocol": PROTOCOL,
                                          "version": VERSION, "screen": "centre"}).decode())
            self.subscribed.set()
            for text in connection:
                message = orjson.loads(text)
                self.messages.append(message)
                if message["type"] == "world":  # nothing to build: ready at once
                    connection.send(orjson.dumps({"type": "world_ready", "trial": message["trial"],
                                                  "build_ms": 0.0}).decode())
                if message["type"] == "frame":
                    self.raw[message["tick"]] = text.encode() if isinstance(text, str) else text
                if message["type"] == "end":
                    break

    def wait(self, timeout: float = 120.0) -> None:
        self.thread.join(timeout)
        assert not self.thread.is_alive(), "no end message"

    def wait_for_frames(self, count: int, timeout: float = 60.0) -> None:
        deadline = time.monotonic() + timeout
        while len(self.raw) < count:
            assert time.monotonic() < deadline and self.thread.is_alive(), "no frames came"
            time.sleep(0.02)

    def kinds(self) -> list[str]:
        return [m["type"] for m in self.messages]
