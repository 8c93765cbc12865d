"""The background fsync of a trial file: every checkpoint is followed by an fsync that starts
after it, a failure reaches the trial, and one thread serves every trial of a process."""

from __future__ import annotations

import threading
from pathlib import Path

import pytest

from bikesim.record import mcap
from bikesim.record.channels import TRIAL_EVENTS
from bikesim.record.mcap import TrialWriter


def test_a_request_made_during_an_fsync_gets_an_fsync_of_its_own(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Data flushed while an fsync runs may miss it, so a request then waits for the next
    one; requests made together share it; drain returns only when it is done."""
    path = tmp_path / "f"
    path.write_bytes(b"x")
    started, release = threading.Event(), threading.Event()
    done: list[int] = []

    def slow_fsync(target: Path) -> None:
        assert target == path
        started.set()
        release.wait(10)
        done.append(len(done) + 1)

    monkeypatch.setattr(mcap, "_fsync_path", slow_fsync)
    fsync = mcap._BackgroundFsync(path)
    fsync.request()
    assert started.wait(10)
    fsync.request()
    fsync.request()
    release.set()
    fsync.drain()
    assert done == [1, 2]


def test_a_failed_fsync_is_raised_by_drain_and_the_thread_serves_the_next_file(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    failing, healthy = tmp_path / "failing", tmp_path / "healthy"
    synced: list[Path] = []

    def fsync(target: Path) -> None:
        if target == failing:
            raise OSError(5, "Input/output error")
        synced.append(target)

    monkeypatch.setattr(mcap, "_fsync_path", fsync)
    broken = mcap._BackgroundFsync(failing)
    broken.request()
    with pytest.raises(OSError, match="Input/output error"):
        broken.drain()
    fine = mcap._BackgroundFsync(healthy)
    fine.request()
    fine.drain()
    assert synced == [healthy]


def test_trials_in_one_process_share_one_fsync_thread(tmp_path: Path) -> None:
    def fsync_threads() -> int:
        return sum(thread.name == "bikesim-fsync" for thread in threading.enumerate())

    for index in range(3):
        with TrialWriter(tmp_path / f"trial-{index:03d}.mcap") as writer:
            writer.write(writer.add_channel(TRIAL_EVENTS), 0, {"kind": "phase", "t": 0.0})
            writer.checkpoint()
        assert (tmp_path / f"trial-{index:03d}.mcap").is_file()
        assert fsync_threads() == 1
