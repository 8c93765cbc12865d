"""Every verb's ``--help`` shows each option's help whole.

The help goes through rich, which reads ``[word]`` as markup and ``:word:`` as an emoji: a
unit such as ``[kg]`` vanished from the text, and ``A:B:STEP`` printed as ``A🅱STEP``."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import pytest
import typer
from typer.testing import CliRunner

from bikesim.cli.app import app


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
