"""Output paths checked before any work: a command that cannot write its result refuses at
once, in one line (exit code 2), instead of failing after the work with a traceback or
leaving part of its output behind."""

from __future__ import annotations

import tempfile
from pathlib import Path

from bikesim.errors import InputError


def check_output_folder(folder: Path, option: str | None = None, *, shown: Path | None = None,
                        ) -> None:
    """Refuse a folder that bikesim could not write into.

    ``folder`` need not exist yet (the command creates it and its parents): its nearest
    existing ancestor must be a folder in which a file can be created. That is tried
    with a real, nameless temporary file, which leaves nothing behind, because the
    permission bits do not say it: a read-only file system refuses even root, while
    root writes into a folder whose bits forbid it. ``shown`` is the path the message
    names (default ``folder``); ``option`` the command-line option that gave it.
    """
    shown = folder if shown is None else shown
    existing = folder
    while not existing.exists() and existing.parent != existing:
        existing = existing.parent
    where = "it" if existing == shown else str(existing)
    if not existing.is_dir():
        raise InputError(f"cannot write into {where}: it is a file, not a folder", file=shown,
                         field=option)
    try:
        with tempfile.TemporaryFile(dir=existing):
            pass
    except OSError as exc:
        raise InputError(f"cannot write into {where} ({exc.strerror or exc})", file=shown,
                         field=option) from None


def check_output_file(path: Path, option: str | None = None) -> None:
    """Refuse an output file that is a folder, or whose folder does not exist or could not be
    written into."""
    if path.is_dir():
        raise InputError("is a folder; a file is wanted here", file=path, field=option)
    check_output_folder(path.parent, option, shown=path)
    if not path.parent.is_dir():
        raise InputError("its folder does not exist", file=path, field=option)


def check_new_file(path: Path, option: str | None = None) -> None:
    """Refuse a new output file that exists (bikesim never overwrites one), or that could
    not be written (:func:`check_output_file`)."""
    if path.exists():
        raise InputError("already exists; bikesim never overwrites it", file=path, field=option)
    check_output_file(path, option)


PLOT_SUFFIXES = (".png", ".pdf", ".svg")
"""What matplotlib writes a plot as, by the file's suffix."""


def check_plot_path(path: Path) -> None:
    """Refuse, before any work, a ``--plot`` file that exists or could not be written."""
    if path.suffix.lower() not in PLOT_SUFFIXES:
        raise InputError(f"must end in {', '.join(PLOT_SUFFIXES)}", file=path, field="--plot")
    check_new_file(path, "--plot")
