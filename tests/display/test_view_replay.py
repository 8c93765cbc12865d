"""``bikesim view``: the frames a replay serves are, tick for tick, those the live run sent."""

from __future__ import annotations

from pathlib import Path

import orjson

from bikesim.record.mcap import read_trial
from tests.conftest import run_cli
from tests.display.live_run import Subscriber, live_run, one_trial_experiment, replaying


def test_a_replay_serves_the_frames_the_live_run_sent_tick_for_tick(tmp_path: Path) -> None:
    experiment = one_trial_experiment(tmp_path)
    with live_run(experiment, tmp_path / "runs", "--pace", "1") as run:
        live = Subscriber(run.url)  # joins before the trial's first frame
        live.wait()
        assert run.wait() == 0, "".join(run.stderr)
    trial = tmp_path / "runs" / "viewed" / "P01" / "trial-001.mcap"
    assert live.kinds()[:2] == ["hello", "world"] and live.kinds()[-1] == "end"
    with replaying(trial, "--speed", "2") as (process, url):
        replayed = Subscriber(url)
        replayed.wait()
        out, err = process.communicate(timeout=60)
    assert process.returncode == 0, err
    logged = {m["tick"]: orjson.dumps(m) for _, m in
              read_trial(trial, ["/display/frame"]).messages["/display/frame"]}
    assert len(logged) > 300  # seven seconds at 58.8 Hz
    # The replay serves every frame the run sent ("played N frames", below), and each frame
    # a renderer receives of it is, byte for byte, the live run's frame of that tick. A
    # renderer receives all of them but for the few a busy machine may make the server skip
    # (it never queues for a renderer), live as in the replay.
    for received in (live.raw, replayed.raw):
        assert len(received) >= 0.95 * len(logged)
        assert all(received[tick] == logged[tick] for tick in received)
    worlds = [m for m in replayed.messages if m["type"] == "world"]
    assert worlds == [m for m in live.messages if m["type"] == "world"]
    ends = [m for m in replayed.messages if m["type"] == "end"]
    assert ends[0]["outcome"] == "cleared"
    assert f"played {len(logged)} frames" in out


def test_a_trial_run_without_a_view_has_none_to_replay(tmp_path: Path) -> None:
    experiment = one_trial_experiment(tmp_path)
    assert run_cli("run", experiment, "--out", tmp_path / "runs").returncode == 0
    trial = tmp_path / "runs" / "viewed" / "P01" / "trial-001.mcap"
    result = run_cli("view", trial, "--port", "127.0.0.1:0")
    assert result.returncode == 2
    (line,) = result.stderr.strip().splitlines()
    assert "run without --view" in line and str(trial) in line
