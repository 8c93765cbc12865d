"""Files that are not finished bikesim trials: with every form of ``bikesim review`` one line
naming the file and the problem, exit code 2, no traceback, and nothing written."""

from __future__ import annotations

import shutil
from collections.abc import Callable
from pathlib import Path
from typing import Any

import orjson
import pytest
from mcap.reader import make_reader
from mcap.writer import Writer

from bikesim.errors import TrialFileError
from bikesim.protocol.protocol import DEFAULT_MEASURES
from bikesim.review import open_trial
from bikesim.review.tables import folder_columns
from tests.cli.test_run_review import WIDE, table_rows
from tests.conftest import DEMO, run_cli
from tests.review.trials import run_trials

PROBLEMS = {
    "truncated": "unreadable or truncated MCAP file",
    "not_mcap": "not an MCAP file",
    "other_tool": "an MCAP file written by another-recorder (profile 'ros1'), not a bikesim trial",
    # bikesim's own files, whose content does not fit the channel's schema
    "no_lanes": "/trial/summary lanes: missing (the channel's schema bikesim.TrialSummary)",
    "no_outcome": "/trial/summary outcome: missing (the channel's schema bikesim.TrialSummary)",
    "lane_index_text": "/trial/summary lanes[0].index: 'first': must be a whole number "
                       "(the channel's schema bikesim.TrialSummary)",
    "lag_missing": "/trial/summary lanes[1].lag.designed: missing (the channel's schema "
                   "bikesim.TrialSummary)",
    "event_time_text": "/trial/events t: '0.5': must be a number (the channel's schema "
                       "bikesim.TrialEvent)",
    "arrival_without_lane": "/trial/events lane: missing (the channel's schema bikesim.TrialEvent)",
    "trial_index_text": "trial metadata trial_index: 'one': must be a whole number",
    "flipped_byte": "unreadable or damaged MCAP file",
}


def edit_summary(edit: Callable[[dict[str, Any]], None]) -> Callable[[str, dict[str, Any]], None]:
    def change(topic: str, message: dict[str, Any]) -> None:
        if topic == "/trial/summary":
            edit(message)
    return change


def first_event_time_as_text(topic: str, message: dict[str, Any]) -> None:
    if topic == "/trial/events" and message["t"] == 0.0:
        message["t"] = "0.5"


def first_arrival_without_its_lane(topic: str, message: dict[str, Any]) -> None:
    if topic == "/trial/events" and message["kind"] == "vehicle_arrive" and message["index"] == 0:
        message.pop("lane")


EDITS: dict[str, Callable[[str, dict[str, Any]], None]] = {
    "no_lanes": edit_summary(lambda summary: summary.pop("lanes")),
    "no_outcome": edit_summary(lambda summary: summary.pop("outcome")),
    "lane_index_text": edit_summary(lambda summary: summary["lanes"][0].update(index="first")),
    "lag_missing": edit_summary(lambda summary: summary["lanes"][1]["lag"].pop("designed")),
    "event_time_text": first_event_time_as_text,
    "arrival_without_lane": first_arrival_without_its_lane,
}


def rewrite(good: Path, path: Path, edit: Callable[[str, dict[str, Any]], None],
            trial_index: str | None = None) -> None:
    """``good`` written again to ``path`` with the official writer, record by record, each
    JSON message passed through ``edit`` (topic, decoded message) first, and the trial
    metadata's ``trial_index`` replaced when given: still a bikesim file."""
    with open(good, "rb") as source, open(path, "wb") as target:
        reader = make_reader(source)
        header = reader.get_header()
        writer = Writer(target)
        writer.start(profile=header.profile, library=header.library)
        summary = reader.get_summary()
        assert summary is not None
        schemas = {sid: writer.register_schema(schema.name, schema.encoding, schema.data)
                   for sid, schema in summary.schemas.items()}
        channels = {cid: writer.register_channel(channel.topic, channel.message_encoding,
                                                 schemas[channel.schema_id])
                    for cid, channel in summary.channels.items()}
        for _schema, channel, message in reader.iter_messages(log_time_order=False):
            decoded = orjson.loads(message.data)
            edit(channel.topic, decoded)
            writer.add_message(channels[channel.id], message.log_time, orjson.dumps(decoded),
                               message.publish_time)
        for record in reader.iter_metadata():
            values = dict(record.metadata)
            if trial_index is not None and "trial_index" in values:
                values["trial_index"] = trial_index
            writer.add_metadata(record.name, values)
        for attachment in reader.iter_attachments():
            writer.add_attachment(attachment.log_time, attachment.create_time, attachment.name,
                                  attachment.media_type, attachment.data)
        writer.finish()


def flip_a_summary_byte(good: Path, path: Path) -> None:
    """``good`` with one byte flipped in the middle of the chunk that holds its summary."""
    data = bytearray(good.read_bytes())
    with open(good, "rb") as stream:
        summary = make_reader(stream).get_summary()
    assert summary is not None
    channel = next(cid for cid, c in summary.channels.items() if c.topic == "/trial/summary")
    chunk = next(c for c in summary.chunk_indexes if channel in c.message_index_offsets)
    data[chunk.chunk_start_offset + chunk.chunk_length // 2] ^= 0xFF
    path.write_bytes(bytes(data))


@pytest.fixture(scope="module")
def good(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return run_trials(DEMO, tmp_path_factory.mktemp("demo"))[1][0]


def bad_file(kind: str, good: Path, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    if kind == "truncated":
        data = good.read_bytes()
        path.write_bytes(data[: len(data) * 2 // 3])
    elif kind == "not_mcap":
        path.write_text("t,speed\n0.0,0.0\n")
    elif kind in EDITS:
        rewrite(good, path, EDITS[kind])
    elif kind == "trial_index_text":
        rewrite(good, path, lambda _topic, _message: None, trial_index="one")
    elif kind == "flipped_byte":
        flip_a_summary_byte(good, path)
    else:
        # A real MCAP file with a topic of the same name, written by another tool.
        with open(path, "wb") as stream:
            writer = Writer(stream)
            writer.start(profile="ros1", library="another-recorder")
            schema = writer.register_schema("std_msgs/String", "jsonschema", b"{}")
            channel = writer.register_channel("/trial/summary", "json", schema)
            writer.add_message(channel, 0, b'{"outcome": "cleared"}', 0)
            writer.finish()
    return path


def assert_one_line(stderr: str, expected: str) -> None:
    assert stderr.strip().splitlines() == [expected], stderr
    assert "Traceback" not in stderr


@pytest.mark.parametrize("kind", sorted(PROBLEMS))
def test_a_bad_trial_file_with_every_option(kind: str, good: Path, tmp_path: Path) -> None:
    path = bad_file(kind, good, tmp_path / "trial-001.mcap")
    outputs = {"--plot": tmp_path / "trial.png", "--export": tmp_path / "tables",
               "--csv": tmp_path / "trials.csv", "--parquet": tmp_path / "trials.parquet"}
    every_option = [text for option, value in outputs.items() for text in (option, str(value))]
    for options in ([], ["--plot", str(outputs["--plot"])], every_option):
        done = run_cli("review", path, *options, cwd=tmp_path)
        assert done.returncode == 2, (options, done.stderr)
        line = done.stderr.strip()
        assert line.startswith(f"bikesim: error: {path}: {PROBLEMS[kind]}"), (options, line)
        assert_one_line(done.stderr, line)
        assert done.stdout == ""
        assert not any(value.exists() for value in outputs.values()), options


# A folder's review reads no events: a damaged event is found by the review of its file.
@pytest.mark.parametrize("kind", sorted(set(PROBLEMS) - {"event_time_text", "arrival_without_lane"}))
def test_a_bad_trial_file_in_a_folder(kind: str, good: Path, tmp_path: Path) -> None:
    folder = tmp_path / "runs" / "demo" / "P01"
    folder.mkdir(parents=True)
    shutil.copy(good, folder / "trial-001.mcap")
    path = bad_file(kind, good, folder / "trial-002.mcap")
    csv = tmp_path / "trials.csv"
    for options in ([], ["--csv", str(csv)]):
        done = run_cli("review", tmp_path / "runs", *options, cwd=tmp_path, columns=WIDE)
        assert done.returncode == 2, (options, done.stderr)
        line = done.stderr.strip()
        assert line.startswith(f"bikesim: error: {path}: {PROBLEMS[kind]}"), (options, line)
        assert_one_line(done.stderr, line)
        assert not csv.exists()


def test_a_folder_prints_its_good_trials_and_names_each_damaged_one(good: Path, tmp_path: Path) -> None:
    folder = tmp_path / "runs" / "demo" / "P01"
    folder.mkdir(parents=True)
    originals = sorted(good.parent.glob("trial-*.mcap"))
    for original in originals:
        shutil.copy(original, folder / original.name)
    damaged = {folder / "trial-008.mcap": "no_lanes", folder / "trial-009.mcap": "flipped_byte"}
    for path, kind in damaged.items():
        bad_file(kind, good, path)
    # trial-NNN.mcap holds trial NNN
    expected_rows = [("P01", str(int(original.stem.removeprefix("trial-")))) for original in originals]
    csv = tmp_path / "trials.csv"
    for options in ([], ["--csv", str(csv)]):
        done = run_cli("review", tmp_path / "runs", *options, cwd=tmp_path, columns=WIDE)
        assert done.returncode == 2, (options, done.stderr)
        assert "Traceback" not in done.stderr
        lines = done.stderr.strip().splitlines()
        assert len(lines) == len(damaged), lines
        for line, (path, kind) in zip(lines, damaged.items(), strict=True):
            assert line.startswith(f"bikesim: error: {path}: {PROBLEMS[kind]}"), line
        rows = [row for row in table_rows(done.stdout) if len(row) == len(folder_columns(DEFAULT_MEASURES))]
        assert [(row[1], row[2]) for row in rows] == expected_rows
        assert not csv.exists()
        if options:
            assert f"--csv {csv} not written: 2 damaged trial files would be missing from it" \
                in done.stdout


def test_a_flipped_byte_anywhere_is_read_or_refused_in_one_line(good: Path, tmp_path: Path) -> None:
    """Whatever byte is flipped, reading every part a review reads either works or raises
    the one-line TrialFileError; never another exception (a traceback for the user)."""
    data = good.read_bytes()
    damaged = tmp_path / "trial-001.mcap"
    refused = 0
    for position in range(0, len(data), len(data) // 120):
        flipped = bytearray(data)
        flipped[position] ^= 0xFF
        damaged.write_bytes(bytes(flipped))
        try:
            view = open_trial(damaged)
            _ = view.events, view.tables(), view.experiment
        except TrialFileError as error:
            assert str(error).startswith(f"{damaged}: "), (position, str(error))
            assert "\n" not in str(error), position
            refused += 1
    assert refused > 0  # the flips do reach what is checked
