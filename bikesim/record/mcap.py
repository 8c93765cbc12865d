"""The one adapter to MCAP: crash-safe trial writing and reading back.

A trial is written to ``trial-NNN.mcap.partial``, flushed and fsynced at
checkpoints, and renamed atomically to ``trial-NNN.mcap`` when finished, so a
file without ``.partial`` is always complete.

Writing goes through the Foxglove SDK's MCAP writer (Rust), which costs about a
third of the pure-Python writer per message; reading uses the official ``mcap``
Python reader with CRC validation.
"""

from __future__ import annotations

import contextlib
import os
import queue
import threading
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from types import TracebackType
from typing import Any

import foxglove
import orjson
from foxglove.mcap import MCAPCompression, MCAPWriteOptions
from mcap.reader import make_reader

from bikesim.errors import BikesimError, TrialFileError, WriteError
from bikesim.record.channels import ChannelSpec

PROFILE = "bikesim"
CHUNK_SIZE = 256 * 1024  # bytes of uncompressed messages per chunk


def partial_path(final: Path) -> Path:
    return final.with_name(final.name + ".partial")


def _fsync_path(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


class _BackgroundFsync:
    """fsyncs a file off the simulation thread; at most one request waits.

    fsync takes about a millisecond here and releases the GIL, so the trial
    goes on while the disk catches up. :meth:`drain` waits for the last one.
    One thread per process (:func:`_fsync_queue`) serves every trial file, so a
    trial does not wait for a thread to be created and scheduled, which on a
    loaded machine took about two milliseconds per trial.
    """

    def __init__(self, path: Path) -> None:
        self._path = path
        self._queued = False  # a request waits in the queue; guarded by _FSYNC_LOCK
        self._idle = threading.Event()
        self._idle.set()
        self._error: Exception | None = None

    def request(self) -> None:
        with _FSYNC_LOCK:
            self._idle.clear()
            if self._queued:  # the fsync still to come covers this request too
                return
            self._queued = True
        _fsync_queue().put(self)

    def run(self) -> None:
        """The fsync itself, on the fsync thread."""
        with _FSYNC_LOCK:
            self._queued = False
        try:
            _fsync_path(self._path)
        except Exception as exc:  # raised by drain; the thread goes on serving other files
            self._error = exc
        with _FSYNC_LOCK:
            if not self._queued:  # a request made during the fsync waits for its own
                self._idle.set()

    def drain(self) -> None:
        self._idle.wait()
        if self._error is not None:
            raise self._error


_FSYNC_LOCK = threading.Lock()
_fsync_requests: queue.SimpleQueue[_BackgroundFsync] | None = None


def _fsync_queue() -> queue.SimpleQueue[_BackgroundFsync]:
    """The queue the fsync thread serves, the thread started on first use."""
    global _fsync_requests
    with _FSYNC_LOCK:
        if _fsync_requests is None:
            requests: queue.SimpleQueue[_BackgroundFsync] = queue.SimpleQueue()

            def serve() -> None:
                while True:
                    requests.get().run()

            threading.Thread(target=serve, name="bikesim-fsync", daemon=True).start()
            _fsync_requests = requests
        return _fsync_requests


def _forget_fsync_thread() -> None:
    """A forked child has no fsync thread (and may hold the lock a parent's thread held):
    it starts its own."""
    global _FSYNC_LOCK, _fsync_requests
    _FSYNC_LOCK = threading.Lock()
    _fsync_requests = None


os.register_at_fork(after_in_child=_forget_fsync_thread)


class TrialWriter:
    """Writes one trial's MCAP file; use as a context manager.

    Messages are JSON (orjson) on channels with a JSON Schema each, in
    LZ4-compressed chunks. A chunk is compressed in the loop, at each checkpoint: LZ4
    takes two thirds of the time of zstd's fastest level there, for files half as big
    again. ``log_time`` is simulation time in ns since the trial started.
    """

    def __init__(self, final_path: Path, working_path: Path | None = None, *,
                 live: tuple[str, int] | None = None) -> None:
        """``working_path``: where the file grows until finished (``<final>.partial``);
        ``live``: (host, port) where the Foxglove SDK's WebSocket server publishes every
        message as it is written, for Foxglove or Lichtblick to show the trial as it runs
        (the server lives as long as the file is open)."""
        self.final_path = final_path
        self.partial = working_path if working_path is not None else partial_path(final_path)
        self._context = foxglove.Context()
        self._live = live
        self._server: Any = None
        self._writer: Any = None
        self._channels: list[Any] = []
        self._fsync: _BackgroundFsync | None = None
        self._failed_by: BaseException | None = None  # what made the first write fail
        self.finished = False

    def __enter__(self) -> TrialWriter:
        self.final_path.parent.mkdir(parents=True, exist_ok=True)
        options = MCAPWriteOptions(compression=MCAPCompression.Lz4, profile=PROFILE,
                                   chunk_size=CHUNK_SIZE)
        try:
            self._writer = foxglove.open_mcap(self.partial, context=self._context,
                                              writer_options=options)
        except (OSError, RuntimeError) as exc:  # the SDK's errors are RuntimeErrors
            raise WriteError.of(self.partial, exc) from None
        self._fsync = _BackgroundFsync(self.partial)
        if self._live is not None:
            host, port = self._live
            try:
                self._server = foxglove.start_server(name="bikesim", host=host, port=port,
                                                     context=self._context)
            except Exception as exc:  # the SDK raises its own error types
                self.finish(complete=False)
                raise BikesimError(f"cannot serve the live view at {host}:{port}: {exc}") from None
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        # Whatever happened, leave a readable file behind; but a trial that did
        # not get its summary written keeps the .partial name: it is not complete.
        if not self.finished and self._writer is not None:
            self.finish(complete=exc is None)

    def add_channel(self, spec: ChannelSpec) -> Any:
        """A channel handle for :meth:`write`: the channel's log function, which a loop that
        encodes its own messages calls as ``handle(json_bytes, stamp_ns)``."""
        schema = foxglove.Schema(name=spec.schema_name, encoding="jsonschema",
                                 data=orjson.dumps(spec.schema))
        channel = foxglove.Channel(spec.topic, schema=schema, message_encoding="json",
                                   context=self._context)
        self._channels.append(channel)
        # Channel.log re-reads the encoding from Rust and type-checks every
        # message before calling the underlying BaseChannel.log; messages here
        # are always encoded JSON bytes, so call that directly.
        return channel.base.log

    def write(self, channel: Any, stamp_ns: int, message: Any) -> None:
        channel(orjson.dumps(message), stamp_ns)

    @staticmethod
    def write_encoded(channel: Any, stamp_ns: int, data: bytes) -> None:
        """Write a message already encoded as JSON bytes."""
        channel(data, stamp_ns)

    def add_metadata(self, name: str, values: dict[str, str]) -> None:
        self._call(self._writer.write_metadata, name, values)

    def add_attachment(self, name: str, media_type: str, data: bytes, stamp_ns: int) -> None:
        self._call(lambda: self._writer.attach(log_time=stamp_ns, create_time=stamp_ns,
                                               name=name, media_type=media_type, data=data))

    def checkpoint(self) -> None:
        """Close the open chunk, hand it to the OS and have it fsynced in the background."""
        assert self._fsync is not None
        self._call(self._writer.flush)
        self._fsync.request()

    def _call(self, write: Callable[..., Any], *args: Any) -> None:
        """One call of the MCAP writer that reaches the disk. The first that fails (the disk
        full, the folder removed) is a :class:`WriteError`, which every later call raises
        again: the SDK's writer takes nothing more after a failed write. A message's own log
        call does not raise (the SDK prints its failure, and the next checkpoint's flush
        fails), so the writer is closed at once: what the trial still logs then reaches no
        file, and quietly."""
        if self._failed_by is not None:
            raise WriteError.of(self.partial, self._failed_by) from None
        try:
            write(*args)
        except (OSError, RuntimeError) as exc:
            self._failed_by = exc
            with contextlib.suppress(OSError, RuntimeError):  # it fails as it did: no matter
                self._writer.close()
            raise WriteError.of(self.partial, exc) from None

    def finish(self, *, complete: bool = True) -> Path:
        """Write the summary section and fsync; a ``complete`` trial is renamed to its final
        name, never over an existing file. Returns where the file is. A file that cannot be
        written to its end is a :class:`WriteError` (after the writer is closed all the same)."""
        assert self._fsync is not None
        for channel in self._channels:
            channel.close()
        if self._server is not None:
            self._server.stop()
            self._server = None
        failure = self._failed_by
        try:
            self._writer.close()
            self._fsync.drain()
            _fsync_path(self.partial)
        except (OSError, RuntimeError) as exc:
            failure = failure or exc
        self.finished = True
        if failure is not None:
            raise WriteError.of(self.partial, failure, self._kept()) from None
        if not complete:
            return self.partial
        try:
            self._rename_finished()
        except OSError as exc:  # the folder made read-only, or removed
            raise WriteError.of(self.final_path, exc,
                                f"the finished trial is kept as {self.partial}") from None
        return self.final_path

    def _kept(self) -> str:
        """What is left of a file that could not be written: an empty one is removed."""
        try:
            if self.partial.stat().st_size > 0:
                return "what reached the disk before is kept in it, for bikesim recover"
            self.partial.unlink()
            return "nothing of it reached the disk, and the empty file is removed"
        except FileNotFoundError:
            return "its folder was removed while it was written, and the file with it"
        except OSError:
            return "what reached the disk before is kept in it, for bikesim recover"

    def _rename_finished(self) -> None:
        # link() fails if the final name exists, so a trial file is never replaced.
        try:
            os.link(self.partial, self.final_path)
        except FileExistsError:
            raise BikesimError(f"{self.final_path} already exists; this trial is kept as "
                               f"{self.partial}") from None
        except OSError:  # a file system without hard links (or a folder that now refuses)
            if self.final_path.exists():
                raise BikesimError(f"{self.final_path} already exists; this trial is kept as "
                                   f"{self.partial}") from None
            os.rename(self.partial, self.final_path)
        else:
            os.unlink(self.partial)
        _fsync_path(self.final_path.parent)


@dataclass
class TrialFile:
    """A trial file read back: metadata, attachments and decoded messages by topic."""

    path: Path
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    attachments: dict[str, bytes] = field(default_factory=dict)
    messages: dict[str, list[tuple[int, Any]]] = field(default_factory=dict)

    def topic(self, topic: str) -> list[tuple[int, Any]]:
        """(log_time [ns], decoded JSON) of every message on ``topic``, in log-time order."""
        return self.messages.get(topic, [])


def iter_raw_messages(path: Path) -> Iterator[tuple[str, int, bytes]]:
    """(topic, log_time, data) of every message, in log-time order, CRCs checked."""
    with open(path, "rb") as stream:
        reader = make_reader(stream, validate_crcs=True)
        for _schema, channel, message in reader.iter_messages(log_time_order=True):
            yield channel.topic, message.log_time, message.data


def require_file(path: Path, what: str = "trial file") -> None:
    """Refuse a ``path`` that is not a file: a folder, or nothing at all."""
    if path.is_dir():
        raise TrialFileError(f"is a folder, not a {what}", file=path)
    if not path.is_file():
        raise TrialFileError(f"no such {what}", file=path)


def read_trial(path: Path, topics: list[str] | None = None) -> TrialFile:
    """Read a finished bikesim trial file (only ``topics``' messages, if given);
    anything else is a :class:`TrialFileError`."""
    require_file(path)
    with open(path, "rb") as stream:
        magic = stream.read(8)
    if magic != b"\x89MCAP0\r\n":
        raise TrialFileError("not an MCAP file", file=path)
    trial = TrialFile(path)
    try:
        with open(path, "rb") as stream:
            reader = make_reader(stream, validate_crcs=True)
            header = reader.get_header()
            if header.profile != PROFILE:
                raise TrialFileError(f"an MCAP file written by {header.library or 'another tool'}"
                                     f" (profile {header.profile!r}), not a bikesim trial",
                                     file=path)
            for record in reader.iter_metadata():
                trial.metadata[record.name] = dict(record.metadata)
            for attachment in reader.iter_attachments():
                trial.attachments[attachment.name] = bytes(attachment.data)
            for _schema, channel, message in reader.iter_messages(topics=topics,
                                                                  log_time_order=True):
                trial.messages.setdefault(channel.topic, []).append(
                    (message.log_time, orjson.loads(message.data)))
    except TrialFileError:
        raise
    except Exception as exc:
        # The mcap reader signals damage with many types (McapError, struct.error,
        # EOFError, ...); whatever it is, the user gets one line, not a traceback.
        raise TrialFileError(f"unreadable or truncated MCAP file ({type(exc).__name__}: {exc})",
                             file=path) from None
    return trial
