"""Every command that writes refuses, before any work, an output it could not write: one line
naming the path, exit code 2, no traceback, and nothing written.

Two places no one can write, root included (the tests may run as root, who writes through
permission bits): a read-only file system (a tmpfs mounted read-only, or a folder without
write permission when not root), and a path under a regular file."""

from __future__ import annotations

import os
import shutil
import subprocess
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from bikesim.review.export import write_table
from bikesim.review.folder import open_trials, trials_table
from tests.cli.test_review_bad_files import assert_one_line
from tests.conftest import DEMO, run_cli
from tests.review.trials import run_trials
from tests.rig.conftest import HANK_RIG


@pytest.fixture(scope="module")
def trial(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return run_trials(DEMO, tmp_path_factory.mktemp("demo"))[1][0]


@pytest.fixture(scope="module")
def results(trial: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A trials table, as ``bikesim review DIR --parquet`` writes it, for ``analyze``."""
    path = tmp_path_factory.mktemp("table") / "trials.parquet"
    write_table(trials_table(open_trials(sorted(trial.parent.glob("trial-*.mcap")))), path, "parquet")
    return path


def _read_only_folder(folder: Path) -> Iterator[Path]:
    folder.mkdir()
    if os.geteuid() != 0:
        folder.chmod(0o555)
        yield folder
        folder.chmod(0o755)
        return
    mounted = subprocess.run(["mount", "-t", "tmpfs", "-o", "ro,size=1m", "tmpfs", str(folder)],
                             capture_output=True, text=True, check=False)
    if mounted.returncode != 0:
        pytest.skip(f"root cannot mount a read-only tmpfs here: {mounted.stderr.strip()}")
    try:
        yield folder
    finally:
        subprocess.run(["umount", str(folder)], check=True)


@pytest.fixture(params=["read-only file system", "under a regular file"])
def unwritable(request: pytest.FixtureRequest, tmp_path: Path) -> Iterator[tuple[Path, str]]:
    """(a folder that cannot be written into, the words the refusal gives as its reason)."""
    if request.param == "read-only file system":
        for folder in _read_only_folder(tmp_path / "read-only"):
            yield folder, ("Read-only file system" if os.geteuid() == 0 else "Permission denied")
    else:
        blocker = tmp_path / "a-file"
        blocker.write_text("not a folder\n")
        yield blocker / "sub", "not a folder"


def listing(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


Command = Callable[[Path, Path, Path], list[str | Path]]
"""(the unwritable folder, a trial file, a results table) → the command's arguments."""

COMMANDS: dict[str, tuple[Command, str]] = {
    # name: (arguments, the output the message names, relative to the unwritable folder)
    "run --out": (lambda out, _t, _r: ["run", DEMO, "--out", out / "runs"], "runs/demo/P01"),
    "batch --out": (lambda out, _t, _r: ["batch", DEMO, "--participants", "1", "--out",
                                         out / "batch"], "batch"),
    "plan --csv": (lambda out, _t, _r: ["plan", DEMO, "--csv", out / "plan.csv"], "plan.csv"),
    "review --plot": (lambda out, t, _r: ["review", t, "--plot", out / "trial.png"], "trial.png"),
    "review --export": (lambda out, t, _r: ["review", t, "--export", out / "tables"], "tables"),
    "review --csv": (lambda out, t, _r: ["review", t, "--csv", out / "trials.csv"], "trials.csv"),
    "review --parquet": (lambda out, t, _r: ["review", t, "--parquet", out / "trials.parquet"],
                         "trials.parquet"),
    "review DIR --csv": (lambda out, t, _r: ["review", t.parent, "--csv", out / "trials.csv"],
                         "trials.csv"),
    "analyze --plot": (lambda out, _t, r: ["analyze", r, "--plot", out / "curves.png"], "curves.png"),
    "analyze --json": (lambda out, _t, r: ["analyze", r, "--json", out / "estimates.json"],
                       "estimates.json"),
    "report --out": (lambda out, _t, r: ["report", r, "--out", out / "report.html"], "report.html"),
    "recover --out": (lambda out, t, _r: ["recover", t.with_name(t.name + ".partial"), "--out",
                                          out / "trial-001.mcap"], "trial-001.mcap"),
    "schema --out": (lambda out, _t, _r: ["schema", "--out", out / "schemas"], "schemas"),
    "virtual-rig --log": (lambda out, _t, _r: ["virtual-rig", "--listen", "udp://127.0.0.1:0",
                                               "--rig", DEMO, "--duration", "0.1", "--log",
                                               out / "commands.jsonl"], "commands.jsonl"),
    "virtual-rig --stats": (lambda out, _t, _r: ["virtual-rig", "--listen", "udp://127.0.0.1:0",
                                                 "--rig", DEMO, "--duration", "0.1", "--stats",
                                                 out / "stats.json"], "stats.json"),
    "rig validate --plot": (lambda out, _t, _r: ["rig", "validate", HANK_RIG, "--plot",
                                                 out / "runs.png"], "runs.png"),
    "vehicle stability --plot": (lambda out, _t, _r: ["vehicle", "stability", "Meijaard2007",
                                                      "--plot", out / "eigen.png"], "eigen.png"),
}


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_a_command_refuses_an_output_it_cannot_write(command: str, unwritable: tuple[Path, str],
                                                     trial: Path, results: Path,
                                                     tmp_path: Path) -> None:
    folder, reason = unwritable
    arguments, output = COMMANDS[command]
    # recover reads a .partial: a complete trial file under that name is one.
    shutil.copy(trial, trial.with_name(trial.name + ".partial"))
    before = listing(tmp_path), listing(trial.parent)
    done = run_cli(*arguments(folder, trial, results), cwd=tmp_path)
    assert done.returncode == 2, done.stderr
    line = done.stderr.strip()
    assert_one_line(done.stderr, line)
    shown = folder / output
    # The message names the output (the stability plot as the value of --plot) and why.
    assert line.startswith(f"bikesim: error: {shown}: ") or f"'{shown}'" in line, line
    assert reason in line, line
    assert done.stdout == ""
    assert (listing(tmp_path), listing(trial.parent)) == before


FILE_OUTPUTS = sorted(name for name in COMMANDS
                      if name not in ("run --out", "batch --out", "review --export", "schema --out"))
"""The commands whose output is one file."""


@pytest.mark.parametrize("command", FILE_OUTPUTS)
def test_a_command_refuses_an_output_file_that_exists(command: str, trial: Path, results: Path,
                                                      tmp_path: Path) -> None:
    """bikesim never overwrites a file: not a colleague's, and not the experiment file given
    by mistake as the output."""
    folder = tmp_path / "outputs"
    folder.mkdir()
    arguments, output = COMMANDS[command]
    shutil.copy(trial, trial.with_name(trial.name + ".partial"))
    existing = folder / output
    existing.write_text("a file somebody keeps\n")
    before = listing(tmp_path), listing(trial.parent)
    done = run_cli(*arguments(folder, trial, results), cwd=tmp_path)
    assert done.returncode == 2, done.stderr
    line = done.stderr.strip()
    assert_one_line(done.stderr, line)
    assert line.startswith(f"bikesim: error: {existing}: ") or f"'{existing}'" in line, line
    assert "already exists; bikesim never" in line, line
    assert done.stdout == ""
    assert existing.read_text() == "a file somebody keeps\n"
    assert (listing(tmp_path), listing(trial.parent)) == before
