"""Every verb's ``--help`` shows each option's help whole, and what the command line's parser
refuses is one line.

The help goes through rich, which reads ``[word]`` as markup and ``:word:`` as an emoji: a
unit such as ``[kg]`` vanished from the text, and ``A:B:STEP`` printed as ``A🅱STEP``."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import pytest
import typer
from typer.testing import CliRunner

from bikesim.cli.app import app
from tests.conftest import DEMO, run_cli


def verbs(command: Any, path: tuple[str, ...] = ()) -> Iterator[tuple[tuple[str, ...], Any]]:
    """(the words that name it, the command) of every verb under ``command``."""
    if hasattr(command, "commands"):
        for name, sub in command.commands.items():
            yield from verbs(sub, (*path, name))
    else:
        yield path, command


VERBS = dict(verbs(typer.main.get_command(app)))


@pytest.mark.parametrize("path", list(VERBS), ids=" ".join)
def test_the_help_shows_every_options_text_as_written(path: tuple[str, ...]) -> None:
    # Wide enough that no line wraps: each text is then on one line of the output.
    shown = CliRunner().invoke(app, [*path, "--help"], env={"COLUMNS": "500"}).output
    texts = [param.help for param in VERBS[path].params if getattr(param, "help", None)]
    assert texts
    for text in texts:
        # A backslash keeps rich from reading the bracket after it as markup.
        assert text.replace("\\[", "[") in shown, text


@pytest.mark.parametrize(("arguments", "expected", "verb"), [
    (("run", DEMO, "--pace", "fast"), "Invalid value for '--pace': Input should be a valid number, "
     "unable to parse string as a number", " run"),
    (("run", DEMO, "--particpant", "P01"),
     "No such option: --particpant (Possible options: --participant)", " run"),
    (("rnu", DEMO), "No such command 'rnu'. Did you mean 'run'?", ""),
    (("batch", DEMO), "Missing option '--participants'.", " batch"),
    (("vehicle", "stability"), "Missing argument 'preset'.", " vehicle stability"),
])
def test_what_the_parser_refuses_is_one_line_and_exit_2(arguments: tuple[object, ...],
                                                        expected: str, verb: str) -> None:
    done = run_cli(*arguments)
    assert done.returncode == 2
    # run_cli runs `python -m bikesim`, which the line names as the command typed.
    assert done.stderr.splitlines() == [
        f"bikesim: error: {expected} (see python -m bikesim{verb} --help)"]
    assert done.stdout == ""


@pytest.mark.parametrize("arguments", [(), ("rig",)])
def test_a_group_without_a_verb_shows_its_help(arguments: tuple[str, ...]) -> None:
    done = run_cli(*arguments)
    assert done.returncode == 2
    assert "Usage: python -m bikesim" in done.stdout + done.stderr
    assert "bikesim: error" not in done.stdout + done.stderr
