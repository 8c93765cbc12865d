"""What every ``bikesim`` command shares: the terminals and the one-line error handlers.

Every :class:`BikesimError` becomes one line on stderr and exit code 2 (bad input) or 1
(failure while running), without a traceback unless ``--debug``; so does what the command
line's parser refuses (an unknown verb or option, a value of the wrong type)."""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

import typer
from typer.core import TyperGroup

from bikesim.cli.terminal import console
from bikesim.errors import BikesimError

# Tables fit COLUMNS (or the terminal), never cutting a number; a pipe without COLUMNS is wide.
stdout = console()
stderr = console(stderr=True)


@dataclass
class Options:
    """The options every command shares, set by the ``bikesim`` callback."""

    debug: bool = False


options = Options()


def guarded(action: Callable[[], Any]) -> None:
    """Run ``action``; a :class:`BikesimError` becomes one line and its exit code."""
    try:
        action()
    except BikesimError as exc:
        if options.debug:
            raise
        stderr.print(f"bikesim: error: {exc}")
        raise typer.Exit(exc.exit_code) from None


class OneLineUsageErrors(TyperGroup):
    """The ``bikesim`` group: what the parser refuses, for it or any verb under it, is one line
    and exit code 2, as any other bad input, instead of a framed usage box.

    A group called without a verb (``bikesim``, ``bikesim rig``) raises the parser's error
    for its help; the help is shown as it was."""

    def make_context(self, info_name: str | None, args: list[str], parent: Any = None,
                     **extra: Any) -> Any:
        with _one_line():
            return super().make_context(info_name, args, parent, **extra)

    def invoke(self, ctx: Any) -> Any:
        with _one_line():
            return super().invoke(ctx)


@contextlib.contextmanager
def _one_line() -> Iterator[None]:
    try:
        yield
    except typer.TyperException as exc:  # the parser's own errors (typer's click)
        message = exc.format_message() if hasattr(exc, "format_message") else str(exc)
        if not message.strip() or "\n" in message.strip():
            raise  # a group called without a verb: its help, shown already or as the message
        where = getattr(exc, "ctx", None)
        command = where.command_path if where is not None else "bikesim"
        stderr.print(f"bikesim: error: {message} (see {command} --help)")
        raise typer.Exit(getattr(exc, "exit_code", 2)) from None
