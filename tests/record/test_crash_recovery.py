"""A trial killed with SIGKILL mid-run leaves a .partial file that `bikesim recover` turns
into a complete, readable trial file holding everything up to the last checkpoint."""

from __future__ import annotations

import io
import itertools
import os
import random
import re
import resource
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
from mcap.stream_reader import StreamReader

from bikesim.foundation.signal_names import BIKE, field_name
from bikesim.record.channels import BIKE_STATE, TRIAL_SUMMARY
from bikesim.record.mcap import TrialWriter, read_trial
from bikesim.record.recorder import BIKE_SIGNALS
from bikesim.record.recover import recover, written_to_the_end
from tests.conftest import ROOT, TWO_LANE_STREET, run_cli

PACE = 4.0  # simulated seconds per wall-clock second while the process runs


def long_trial(tmp_path: Path) -> Path:
    """A 30 s trial: the rider never finds a gap long enough, traffic keeps coming until the
    last car has passed at 28.9 s (every designed vehicle must pass within the timeout)."""
    path = tmp_path / "long.yaml"
    path.write_text(f"""
name: long
seed: 5
traffic: {{scenario: "{TWO_LANE_STREET}"}}
rider: {{critical_gap: 6.0, pedal_torque: 30.0}}
trials:
  - timeout: 30
    lanes:
      near: {{lag: 1.0, gaps: [{", ".join(["2.0"] * 11)}], speed: 11.2}}
      far: {{lag: 1.5, gaps: [{", ".join(["2.0"] * 11)}], speed: 11.2}}
""")
    return path


def test_sigkill_10_s_into_a_30_s_trial_is_recovered_with_the_first_9_s(tmp_path: Path) -> None:
    experiment = long_trial(tmp_path)
    out = tmp_path / "runs"
    partial = out / "long" / "P01" / "trial-001.mcap.partial"
    process = subprocess.Popen(
        [sys.executable, "-m", "bikesim", "run", str(experiment), "--out", str(out),
         "--pace", str(PACE)], cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 120
        while not partial.exists():  # SUMO and the network are ready; the trial starts
            assert process.poll() is None, process.stderr.read() if process.stderr else ""
            assert time.monotonic() < deadline
            time.sleep(0.01)
        time.sleep(10.0 / PACE)
        os.kill(process.pid, signal.SIGKILL)
    finally:
        process.wait(timeout=30)
    assert process.returncode == -signal.SIGKILL
    assert partial.exists() and not partial.with_suffix("").exists()

    done = run_cli("recover", partial)
    assert done.returncode == 0, done.stderr
    recovered = partial.with_name("trial-001.mcap")
    assert recovered.is_file() and partial.is_file()  # the original is never deleted
    trial = read_trial(recovered)  # the official reader, CRCs checked
    # One line in plain words: what was recovered (all but the summary recover adds), and
    # what was lost, never the reader's exception.
    stamps = [stamp for messages in trial.messages.values() for stamp, _ in messages]
    assert done.stdout.startswith(f"{recovered}: recovered {len(stamps) - 1} messages, up to "
                                  f"t = {max(stamps) / 1e9:.3f} s; outcome aborted. ")
    assert done.stdout.count("\n") == 1 and "Error" not in done.stdout
    assert done.stdout.endswith((" are lost.\n", " unchecked bytes).\n", " never reached the disk.\n"))
    # The same trial run to its end (same seed, so the same messages) is the reference:
    # every message it has before 9 s must be in the recovered file.
    complete = run_cli("run", experiment, "--out", tmp_path / "complete")
    assert complete.returncode == 0, complete.stderr
    reference = read_trial(tmp_path / "complete" / "long" / "P01" / "trial-001.mcap")
    for topic in ("/bike/state", "/rider/input", "/traffic/vehicles", "/trial/events"):
        expected = [m for m in reference.topic(topic) if m[0] < 9_000_000_000]
        got = [m for m in trial.topic(topic) if m[0] < 9_000_000_000]
        assert expected and got == expected, topic
    assert max(s for s, _ in trial.topic("/bike/state")) < 30e9  # it really was cut short
    summary = trial.topic("/trial/summary")[-1][1]
    assert summary["outcome"] == "aborted" and "recovered" in summary["reason"]
    # The recovered measures still compare every designed gap seen with what was achieved.
    near = summary["lanes"][0]
    achieved = [a for a in near["gaps"]["achieved"] if a is not None]
    assert len(achieved) >= 3
    assert all(abs(a - 2.0) < 1e-6 for a in achieved)
    meta = trial.metadata["trial"]
    assert meta["outcome"] == "aborted" and meta["recovered_from"] == partial.name
    assert meta["experiment"] == "long" and "experiment.resolved.yaml" in trial.attachments
    assert "network.net.xml" in trial.attachments
    # A second recovery never replaces the first.
    again = run_cli("recover", partial)
    assert again.returncode == 2 and "already exists" in again.stderr


def test_recover_refuses_a_file_that_is_not_a_partial_trial(tmp_path: Path) -> None:
    junk = tmp_path / "trial-001.mcap.partial"
    junk.write_bytes(b"not an mcap file at all")
    done = run_cli("recover", junk)
    assert done.returncode == 2
    assert done.stderr.count("\n") == 1 and "not an MCAP file" in done.stderr
    assert not (tmp_path / "trial-001.mcap").exists()


def test_every_phase_change_is_checkpointed_at_the_next_log_sample(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The recorder checkpoints (flush + fsync) at its first step after a phase change
    (within one logging period, 10 ms), as well as once per simulated second."""
    from bikesim.protocol.load import load_experiment
    from bikesim.record.mcap import TrialWriter
    from bikesim.record.recorder import TrialRecorder
    from bikesim.session.trial import run_trial

    written: list[int] = []
    checkpoints: list[int] = []
    sample, checkpoint = TrialRecorder._sample, TrialWriter.checkpoint

    def spy_sample(self: TrialRecorder, stamp_ns: int) -> None:
        written.append(stamp_ns)
        sample(self, stamp_ns)

    def spy_checkpoint(self: TrialWriter) -> None:
        checkpoints.append(max(written, default=0))
        checkpoint(self)

    monkeypatch.setattr(TrialRecorder, "_sample", spy_sample)
    monkeypatch.setattr(TrialWriter, "checkpoint", spy_checkpoint)
    loaded = load_experiment(ROOT / "experiments" / "demo.yaml")
    result = run_trial(loaded, loaded.trials[0], "P01", tmp_path / "trial-001.mcap")
    trial = read_trial(result.path, topics=["/trial/events"])
    phases = [stamp for stamp, event in trial.topic("/trial/events") if event["kind"] == "phase"]
    assert len(phases) >= 3
    for stamp in phases[:-1]:  # the last one ends the trial, which finishes the file
        assert any(stamp <= c <= stamp + 10_000_000 for c in checkpoints), stamp / 1e9
    gaps = [b - a for a, b in itertools.pairwise(checkpoints)]
    assert max(gaps) <= 1_000_000_000


# --- What the writer leaves, and what recover says of it -------------------------------
# Trials written with the real writer and a synthetic bicycle: 100 messages a second, a
# checkpoint every second, as the recorder does.

STATE_PERIOD_NS = 10_000_000


def write_states(writer: TrialWriter, channel: Any, first: int, count: int,
                 rng: random.Random) -> None:
    """``count`` /bike/state messages from sample ``first`` on, with values that do not
    compress to nothing."""
    for k in range(first, first + count):
        writer.write(channel, k * STATE_PERIOD_NS,
                     {field_name(signal, BIKE): rng.uniform(-10.0, 10.0) for signal in BIKE_SIGNALS})


def finished_trial(path: Path, seconds: int = 3, outcome: str = "cleared") -> bytes:
    """A complete trial file at ``path``: ``seconds`` of states, then the summary and the
    ``trial`` metadata, in the order the trial runner writes them. Returns its bytes."""
    rng = random.Random(3)
    start = {"experiment": "synthetic", "trial_index": "1", "designs": "[]"}
    with TrialWriter(path) as writer:
        writer.add_metadata("trial_start", start)
        state, summary = writer.add_channel(BIKE_STATE), writer.add_channel(TRIAL_SUMMARY)
        for second in range(seconds):
            write_states(writer, state, second * 100, 100, rng)
            writer.checkpoint()
        end_ns = seconds * 100 * STATE_PERIOD_NS
        writer.write(summary, end_ns, {"outcome": outcome, "reason": "crossed", "lanes": []})
        writer.add_metadata("trial", {**start, "outcome": outcome, "reason": "crossed"})
    return path.read_bytes()


def record_offsets(data: bytes) -> list[tuple[int, str]]:
    """(byte offset, record type) of every top-level record, by the official reader."""
    stream = io.BytesIO(data)
    offsets, start = [], 8
    for record in StreamReader(stream, emit_chunks=True).records:
        offsets.append((start, type(record).__name__))
        start = stream.tell()
    return offsets


def test_a_chunk_cut_off_mid_write_is_named_in_plain_words_with_what_was_lost(
        tmp_path: Path) -> None:
    """The file as a SIGKILL leaves it: what the writer had handed to the OS, copied while
    the writer is still writing the next chunk."""
    rng = random.Random(5)
    killed = tmp_path / "killed" / "trial-001.mcap.partial"
    killed.parent.mkdir()
    with TrialWriter(tmp_path / "trial-001.mcap") as writer:
        writer.add_metadata("trial_start", {"trial_index": "1", "designs": "[]"})
        state = writer.add_channel(BIKE_STATE)
        write_states(writer, state, 0, 200, rng)
        writer.checkpoint()
        checkpointed = writer.partial.stat().st_size
        # The next chunk reaches the disk in pieces: its header, then each compressed block.
        after, sizes = 0, {checkpointed}
        while len(sizes) < 3:
            write_states(writer, state, 200 + after, 1, rng)
            after += 1
            sizes.add(writer.partial.stat().st_size)
            assert after < 100_000
        shutil.copyfile(writer.partial, killed)
    done = run_cli("recover", killed)
    assert done.returncode == 0, done.stderr
    recovered = killed.with_name("trial-001.mcap")
    assert [s for s, _ in read_trial(recovered).topic("/bike/state")] == [
        k * STATE_PERIOD_NS for k in range(200)]  # every message before the checkpoint
    line = done.stdout.removesuffix("\n")
    assert "\n" not in line and "RecordLengthLimitExceeded" not in line
    prefix = (f"{recovered}: recovered 200 messages, up to t = 1.990 s; outcome aborted. The last "
              "chunk was cut off mid-write, before its length and checksum were written: the "
              "messages logged after t = 1.990 s are lost (at least ")
    assert line.startswith(prefix), line
    rest = re.fullmatch(r"(\d+) of them, up to t = (\d+\.\d{3}) s, in its (\d+) unchecked "
                        r"bytes\)\.", line.removeprefix(prefix))
    assert rest is not None, line
    seen, until, unchecked = rest.groups()
    # The messages seen are the first ones written after the checkpoint, in the bytes after it.
    assert 1 <= int(seen) <= after
    assert until == f"{(199 + int(seen)) * STATE_PERIOD_NS / 1e9:.3f}"
    assert int(unchecked) == killed.stat().st_size - checkpointed


def test_a_chunk_whose_checksum_fails_is_named_with_what_is_left_out(tmp_path: Path) -> None:
    data = bytearray(finished_trial(tmp_path / "trial-001.mcap"))
    chunks = [offset for offset, kind in record_offsets(bytes(data)) if kind == "Chunk"]
    second = chunks[1]
    data[second + 9 + 24] ^= 0x01  # the uncompressed CRC, after opcode, length, times and size
    damaged = tmp_path / "flipped" / "trial-001.mcap.partial"
    damaged.parent.mkdir()
    damaged.write_bytes(bytes(data))
    assert not written_to_the_end(damaged)
    done = recover(damaged)
    assert done.describe() == (
        f"{done.path}: recovered 100 messages, up to t = 0.990 s; outcome aborted. The chunk at "
        f"byte {second} fails its checksum (its bytes changed on disk): the "
        f"{len(data) - second} bytes from byte {second} on are left out, and the messages logged "
        "after t = 0.990 s are lost.")


def test_a_complete_partial_is_recovered_unchanged_with_its_recorded_outcome(
        tmp_path: Path) -> None:
    """The run stopped after the file's last byte and before its rename."""
    complete = finished_trial(tmp_path / "trial-001.mcap", outcome="timeout")
    partial = tmp_path / "kept" / "trial-001.mcap.partial"
    partial.parent.mkdir()
    partial.write_bytes(complete)
    assert written_to_the_end(partial)
    done = run_cli("recover", partial)
    assert done.returncode == 0, done.stderr
    recovered = partial.with_name("trial-001.mcap")
    assert recovered.read_bytes() == complete and partial.read_bytes() == complete
    assert read_trial(recovered).metadata["trial"]["outcome"] == "timeout"
    assert done.stdout == (f"{recovered}: complete (the writer finished it; the run stopped "
                           "before renaming it): copied unchanged, 301 messages, up to t = 3.000 s, "
                           "outcome timeout as recorded\n")
    # Cut anywhere short of its closing magic, it is no longer a file the writer finished.
    for cut in (1, 8, 40, len(complete) // 2):
        partial.write_bytes(complete[:-cut])
        assert not written_to_the_end(partial), cut


def test_a_partial_cut_off_after_its_summary_keeps_the_recorded_outcome(tmp_path: Path) -> None:
    """Cut off while the writer wrote the index after the data: every message and the
    recorded summary are there."""
    final = tmp_path / "trial-001.mcap"
    complete = finished_trial(final, outcome="cleared")
    data_end = next(offset for offset, kind in record_offsets(complete) if kind == "DataEnd")
    cut = (data_end + len(complete)) // 2
    partial = tmp_path / "cut" / "trial-001.mcap.partial"
    partial.parent.mkdir()
    partial.write_bytes(complete[:cut])
    assert not written_to_the_end(partial)
    done = recover(partial)
    trial, reference = read_trial(done.path), read_trial(final)
    assert trial.messages == reference.messages  # the recorded summary among them
    assert trial.topic("/trial/summary")[0][1]["outcome"] == "cleared"
    assert trial.metadata["trial"] == {**reference.metadata["trial"],
                                       "recovered_from": partial.name}
    line = done.describe()
    assert line.startswith(f"{done.path}: recovered 301 messages, up to t = 3.000 s, outcome "
                           "cleared as recorded: the trial had finished, and the file was cut off "
                           "after its last message, at byte ")
    assert line.endswith("; no message is lost")


def closed_on_an_error(folder: Path, states: int, rng: random.Random) -> Path:
    """The ``.partial`` a trial leaves in ``folder`` when an exception ends it inside the
    writer's block after ``states`` /bike/state messages."""
    with pytest.raises(RuntimeError), TrialWriter(folder / "trial-001.mcap") as writer:
        writer.add_metadata("trial_start", {"trial_index": "1", "designs": "[]"})
        write_states(writer, writer.add_channel(BIKE_STATE), 0, states, rng)
        raise RuntimeError("the loop failed")
    return folder / "trial-001.mcap.partial"


def test_a_partial_closed_on_an_error_before_its_summary_is_recovered_as_aborted(
        tmp_path: Path) -> None:
    """An exception inside the writer's block: the file is closed, footer and all, under its
    .partial name and without a summary; it is no finished trial."""
    partial = closed_on_an_error(tmp_path, 150, random.Random(9))
    assert written_to_the_end(partial) and not (tmp_path / "trial-001.mcap").exists()
    done = recover(partial)
    assert (done.kind, done.outcome, done.messages) == ("aborted", "aborted", 150)
    assert done.describe() == (f"{done.path}: recovered 150 messages, up to t = 1.490 s; outcome "
                               "aborted. The file was closed without its trial summary; no message "
                               "is lost.")
    assert read_trial(done.path).topic("/trial/summary")[0][1]["outcome"] == "aborted"


def test_a_recovery_killed_midway_does_not_stand_in_the_way_of_the_next(tmp_path: Path) -> None:
    """What a killed ``bikesim recover`` leaves (its working file, half written) is taken
    for no trial: the next recovery of the same .partial replaces it and succeeds."""
    partial = closed_on_an_error(tmp_path, 50, random.Random(11))
    (tmp_path / "trial-001.mcap.recovering").write_bytes(b"half a file")
    done = run_cli("recover", partial)
    assert done.returncode == 0, done.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["trial-001.mcap", "trial-001.mcap.partial"]
    assert len(read_trial(tmp_path / "trial-001.mcap").topic("/bike/state")) == 50


def test_a_partial_a_run_is_still_writing_is_not_recovered(tmp_path: Path) -> None:
    """Recovering the trial a run is riding would give the trial's own name to a copy cut
    off mid-trial, and the participant would then ride a trial they finished once more."""
    from tests.cli.test_run_resume import start_paced, wait_for

    out, log = tmp_path / "runs", tmp_path / "run.log"
    folder = out / "demo" / "P01"
    partial = folder / "trial-001.mcap.partial"
    process = start_paced(ROOT / "experiments" / "demo.yaml", out, log, pace=1.0)
    try:
        wait_for(partial.exists, process, log)
        refused = run_cli("recover", partial)
        assert process.poll() is None, "the run must still be writing the trial"
    finally:
        process.send_signal(signal.SIGINT)
        process.wait(timeout=60)
    assert refused.returncode == 2 and refused.stdout == ""
    assert refused.stderr == (f"bikesim: error: {folder}: another bikesim run is running this "
                              "participant's trials; wait for it to end\n")
    assert sorted(p.name for p in folder.iterdir()) == ["session.jsonl", "trial-001.mcap"]
    assert "recovered_from" not in read_trial(folder / "trial-001.mcap").metadata["trial"]


def limit_file_size(limit: int) -> Callable[[], None]:
    """A child's set-up: no file it writes grows past ``limit`` bytes, as under a quota or
    on a full disk (a write past it fails with EFBIG rather than ending the process)."""
    def set_limit() -> None:
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
    return set_limit


def test_a_trial_file_the_disk_stops_taking_ends_the_run_in_one_line_and_is_recoverable(
        tmp_path: Path) -> None:
    out = tmp_path / "runs"
    folder = out / "demo" / "P01"
    partial = folder / "trial-001.mcap.partial"
    run = [sys.executable, "-m", "bikesim", "run", str(ROOT / "experiments" / "demo.yaml"),
           "--out", str(out)]
    stopped = subprocess.run(run, cwd=ROOT, capture_output=True, text=True,
                             preexec_fn=limit_file_size(200_000))
    assert stopped.returncode == 1
    assert stopped.stderr.splitlines()[-1] == (
        f"bikesim: error: {partial}: cannot write it: the system refused a write; what reached "
        "the disk before is kept in it, for bikesim recover"), stopped.stderr
    # Before it, at most the SDK's own line with the system's reason, once.
    assert len(stopped.stderr.splitlines()) <= 3 and "Traceback" not in stopped.stderr
    assert sorted(p.name for p in folder.iterdir()) == ["session.jsonl", partial.name]
    recovered = recover(partial)
    assert recovered.outcome == "aborted" and recovered.messages > 0
    # With room again, the same command goes on: the trial is ridden again from its start.
    os.unlink(recovered.path)
    resumed = subprocess.run(run, cwd=ROOT, capture_output=True, text=True)
    assert resumed.returncode == 0, resumed.stderr
    assert "trial 1: in flight when the previous run stopped" in resumed.stdout + resumed.stderr
    assert (folder / "trial-001.mcap").is_file()
