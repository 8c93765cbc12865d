"""Files that are not finished bikesim trials: with every form of ``bikesim review`` one line
naming the file and the problem, exit code 2, no traceback, and nothing written."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
from mcap.writer import Writer

from tests.conftest import DEMO, run_cli
from tests.review.trials import run_trials

PROBLEMS = {
    "truncated": "unreadable or truncated MCAP file",
    "not_mcap": "not an MCAP file",
    "other_tool": "an MCAP file written by another-recorder (profile 'ros1'), not a bikesim trial",
}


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


@pytest.mark.parametrize("kind", sorted(PROBLEMS))
def test_a_bad_trial_file_in_a_folder(kind: str, good: Path, tmp_path: Path) -> None:
    folder = tmp_path / "runs" / "demo" / "P01"
    folder.mkdir(parents=True)
    shutil.copy(good, folder / "trial-001.mcap")
    path = bad_file(kind, good, folder / "trial-002.mcap")
    csv = tmp_path / "trials.csv"
    for options in ([], ["--csv", str(csv)]):
        done = run_cli("review", tmp_path / "runs", *options, cwd=tmp_path)
        assert done.returncode == 2, (options, done.stderr)
        line = done.stderr.strip()
        assert line.startswith(f"bikesim: error: {path}: {PROBLEMS[kind]}"), (options, line)
        assert_one_line(done.stderr, line)
        assert not csv.exists()
