"""The append-only session log, ``session.jsonl``, one JSON object per line, fsynced.

Every record has ``event`` and ``wall_time`` (UTC, ISO 8601). ``bikesim run`` writes
``session_start`` (experiment, participant, seed, plan and plan hash) when a session
begins, ``session_resume`` each time a later run picks it up, ``trial_start`` and
``trial_end`` around every trial, and ``trial_failed`` when a trial found unfinished is
to be run again (see :mod:`bikesim.record.resume`).
"""

from __future__ import annotations

import contextlib
import os
import sys
from collections.abc import Iterator
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import orjson

from bikesim.errors import BikesimError, InputError, WriteError


def fsync_folder(folder: Path) -> None:
    """Make a folder's new or renamed entries durable (a no-op where folders cannot be opened)."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass  # some file systems refuse fsync on a folder; the entries are still written
    finally:
        os.close(fd)


class SessionLog:
    """Records the seed, the plan and the start and end of every trial of one participant."""

    def __init__(self, path: Path) -> None:
        self.path = path

    def append(self, event: str, **fields: Any) -> dict[str, Any]:
        """Append one record and fsync it before returning; returns the record. A record
        the disk does not take (full, read-only, the folder gone) is a :class:`WriteError`,
        and the log is left as it was before it."""
        record = {"event": event, "wall_time": datetime.now(UTC).isoformat(), **fields}
        line = orjson.dumps(record) + b"\n"
        created = not self.path.exists()
        size = 0
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            with open(self.path, "ab", buffering=0) as stream:  # nothing left in a buffer
                size = stream.tell()
                # A power cut can leave the last line cut short; start on a line of our own
                # so that every record written after it still reads as JSON.
                if not created and size > 0 and not _ends_with_newline(self.path):
                    line = b"\n" + line
                try:
                    unwritten = memoryview(line)
                    while unwritten:
                        unwritten = unwritten[stream.write(unwritten):]
                    os.fsync(stream.fileno())
                except OSError:
                    with contextlib.suppress(OSError):
                        stream.truncate(size)  # no half record of ours
                    raise
            if created:
                fsync_folder(self.path.parent)
        except OSError as exc:
            if created and size == 0:
                self.path.unlink(missing_ok=True)
            raise WriteError.of(self.path, exc, f"the {event} record is not logged") from None
        return record


def move_without_overwriting(folder: Path, source: str, target: str) -> None:
    """Rename within ``folder``, never over an existing file."""
    src, dst = folder / source, folder / target
    try:
        os.link(src, dst)
    except FileExistsError:
        raise BikesimError(f"{dst} already exists; {src} is left as it is") from None
    except OSError:  # a file system without hard links
        if dst.exists():
            raise BikesimError(f"{dst} already exists; {src} is left as it is") from None
        os.rename(src, dst)
    else:
        os.unlink(src)


def _ends_with_newline(path: Path) -> bool:
    with open(path, "rb") as stream:
        stream.seek(-1, os.SEEK_END)
        return stream.read(1) == b"\n"


@dataclass(frozen=True)
class SessionRecords:
    """A session log read back: its records in order, and the line numbers (1-based) of any
    line that is not a JSON object (a write cut short by a power cut)."""

    records: tuple[dict[str, Any], ...]
    damaged_lines: tuple[int, ...]


def read_session_log(path: Path) -> SessionRecords:
    """Every record of ``path`` (none if it does not exist), skipping damaged lines."""
    if not path.is_file():
        return SessionRecords((), ())
    records: list[dict[str, Any]] = []
    damaged: list[int] = []
    for number, line in enumerate(path.read_bytes().split(b"\n"), start=1):
        if not line.strip():
            continue
        try:
            record = orjson.loads(line)
        except orjson.JSONDecodeError:
            damaged.append(number)
            continue
        if isinstance(record, dict) and isinstance(record.get("event"), str):
            records.append(record)
        else:
            damaged.append(number)
    return SessionRecords(tuple(records), tuple(damaged))


@contextlib.contextmanager
def participant_lock(root: Path, busy: str = "another bikesim run is running this "
                     "participant's trials; wait for it to end") -> Iterator[None]:
    """Hold the participant's folder for one run: a second ``bikesim run`` of the same
    participant at the same time would write the same trials (a batch holds its folder
    so, ``busy`` saying so). The lock goes with the process, so a killed run never leaves
    it behind."""
    if sys.platform == "win32":
        yield
        return
    import fcntl

    try:
        root.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"cannot create the output folder ({exc.strerror})", file=root) from None
    fd = os.open(root, os.O_RDONLY)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise InputError(busy, file=root) from None
        yield
    finally:
        os.close(fd)
