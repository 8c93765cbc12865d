"""``bikesim run --console``: a console that cannot be served is one line and exit 2 before
anything is written; one that can shows a real session, its plan, its status and its trial."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from tests.conftest import DEMO, run_cli
from tests.display.browser import BrowserPage, chromium, open_page
from tests.display.live_run import live_run, one_trial_experiment

__all__ = ["chromium", "open_page"]  # the fixtures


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
    with live_run(experiment, tmp_path / "runs", "--pace", "0.5", serve="--console") as run:
        lines = run.stderr
        assert "participant's view" not in "".join(lines)
        page = open_page(run.url, {"width": 1280, "height": 720})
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
        assert run.wait(timeout=60) == 0, "".join(lines)
