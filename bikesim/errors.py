"""The one exception tree of bikesim.

The CLI turns a :class:`BikesimError` into one line on stderr and its
``exit_code``: 2 for bad input (nothing has run, nothing was written), 1 for a
failure while running.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any


class BikesimError(Exception):
    """Root of every error bikesim raises on purpose."""

    exit_code: int = 1


class InputError(BikesimError):
    """Bad input: a file, a field or a value that cannot be used.

    The message names, where known, the file, the line and column (both from 1),
    the field path, the value and what is allowed, so one line tells the user what
    to fix: ``file:line:column: field: value: problem``.
    """

    exit_code = 2

    def __init__(
        self,
        problem: str,
        *,
        file: Path | str | None = None,
        line: int | None = None,
        column: int | None = None,
        field: str | None = None,
        value: Any = None,
        has_value: bool = False,
    ) -> None:
        self.problem = problem
        self.file = None if file is None else str(file)
        self.line = line
        self.column = None if line is None else column
        self.field = field
        self.value = value
        self.has_value = has_value
        super().__init__(self._format())

    def _format(self) -> str:
        where = ""
        if self.file is not None:
            where = self.file
            if self.line is not None:
                where += f":{self.line}" if self.column is None else f":{self.line}:{self.column}"
            where += ": "
        field = f"{self.field}: " if self.field else ""
        value = f"{_short_repr(self.value)}: " if self.has_value else ""
        return f"{where}{field}{value}{self.problem}"


class NetworkBuildError(InputError):
    """netconvert rejected a scenario's plain-XML network."""


class SumoError(BikesimError):
    """SUMO (through libsumo) failed or was used wrongly at run time."""


class SumoAlreadyRunningError(SumoError):
    """A second SUMO was asked for in a process that already runs one."""


class TrialFileError(InputError):
    """A trial file that cannot be read: not MCAP, truncated, or not bikesim's."""


class WriteError(BikesimError):
    """A file bikesim writes that the system will not take: the disk full, the folder
    made read-only or removed while a run writes there."""

    @classmethod
    def of(cls, path: Path, exc: BaseException, kept: str = "") -> WriteError:
        """``path`` could not be written because of ``exc``; ``kept``: what is left, and
        what to do (appended after a semicolon)."""
        if isinstance(exc, OSError) and exc.strerror:
            why = exc.strerror
        elif "I/O error" in str(exc):
            # The Foxglove SDK's MCAP writer does not pass the system's reason on.
            why = "the system refused a write"
        else:
            why = str(exc)
        try:
            folder = path.parent
            while not folder.exists() and folder != folder.parent:
                folder = folder.parent
            if os.statvfs(folder).f_bavail == 0:
                why = "the disk is full"
        except OSError:
            pass
        return cls(f"{path}: cannot write it: {why}" + (f"; {kept}" if kept else ""))


def _short_repr(value: Any, limit: int = 60) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."
