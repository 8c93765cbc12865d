"""``bikesim run --console``: a console that cannot be served is one line and exit 2 before
anything is written; one that can shows a real session, its plan, its status and its trial."""

from __future__ import annotations

import os
import re
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path

from tests.conftest import DEMO, ROOT, run_cli
from tests.display.browser import BrowserPage, chromium, open_page
from tests.display.live_run import one_trial_experiment

__all__ = ["chromium", "open_page"]  # the fixtures


def test_the_consoles_port_in_use_is_refused_before_anything_is_written(tmp_path: Path) -> None:
    taken = socket.create_server(("127.0.0.1", 0))
    try:
        port = taken.getsockname()[1]
        result = run_cli("run", DEMO, "--out", tmp_path / "runs", "--pace", "1",
                         "--console", f"127.0.0.1:{port}")
    finally:
        taken.close()
    assert result.returncode == 2, result.stderr
    assert "Traceback" not in result.stderr
    (line,) = result.stderr.strip().splitlines()
    assert f"--console: '127.0.0.1:{port}': cannot listen there" in line
    assert result.stdout == ""
    assert not (tmp_path / "runs").exists()


def test_a_console_beside_a_view_or_with_no_pace_is_refused(tmp_path: Path) -> None:
    for options, expected in (
        (("--pace", "1", "--view", "0", "--console", "0"), "serves the console too"),
        (("--console", "8767"), "add --realtime, or --pace 1"),
        (("--pace", "1", "--console", "x:y"), "expected [HOST:]PORT"),
    ):
        result = run_cli("run", DEMO, "--out", tmp_path / "runs", *options)
        assert result.returncode == 2, result.stderr
        (line,) = result.stderr.strip().splitlines()
        assert expected in line and "--console" in line
        assert not (tmp_path / "runs").exists()


def test_a_console_alone_shows_a_real_session_as_it_runs(
        tmp_path: Path, open_page: Callable[..., BrowserPage]) -> None:
    """No participant's view: the trial starts without waiting for one, and the console gets
    the plan, the status with the designed gaps and the loop's timing, and the frames."""
    experiment = one_trial_experiment(tmp_path)
    process = subprocess.Popen(
        [sys.executable, "-m", "bikesim", "run", str(experiment), "--out", str(tmp_path / "runs"),
         "--pace", "0.5", "--console", "127.0.0.1:0"],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        env=dict(os.environ, COLUMNS="200"))
    lines: list[str] = []
    assert process.stderr is not None
    reader = threading.Thread(target=lambda: lines.extend(process.stderr or ()), daemon=True)
    reader.start()
    try:
        deadline = time.monotonic() + 60
        while not (found := re.search(r"operator's console at (\S+)", "".join(lines))):
            assert process.poll() is None and time.monotonic() < deadline, "".join(lines)
            time.sleep(0.05)
        assert "participant's view" not in "".join(lines)
        page = open_page(found.group(1), {"width": 1280, "height": 720})
        state = "window.bikesimConsole.state()"
        page.page.wait_for_function(f"{state}.role === 'driver' && {state}.session !== null",
                                    timeout=60_000)
        page.page.wait_for_function(f"{state}.status !== null && {state}.frames > 0",
                                    timeout=60_000)
        shown = page.evaluate(state)
        assert shown["session"]["participant"] == "P01"
        [trial] = shown["session"]["trials"]
        assert trial["trial"] == 1 and trial["lanes"]["near"]["lag"] == 2.0
        status = shown["status"]
        assert status["trial"] == 1
        # The loop is paced by --pace, not in real time: no pacer's timing.
        assert status["timing"] is None and status["rig_link"] is None
        assert status["view_link"]["frames_sent"] >= 0
        assert all(gap["opens"] + gap["length"] > status["t"] for gap in status["gaps"])
        page.page.wait_for_function(
            f"{state}.session.trials[0].state === 'done'", timeout=60_000)
        # Before the session's end closes the server (the page then tries to reconnect).
        assert page.errors == []
        done = page.evaluate(state)["session"]["trials"][0]
        assert done["outcome"] in ("cleared", "collision", "timeout")
        assert process.wait(timeout=60) == 0, "".join(lines)
    finally:
        if process.poll() is None:
            process.kill()
        process.wait()
