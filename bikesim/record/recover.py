"""Recovering a trial file whose run stopped before it was renamed to its final name.

A trial is written as ``trial-NNN.mcap.partial`` and flushed at every phase change
and every simulated second (:mod:`bikesim.record.recorder`), so after a crash,
even SIGKILL or a power cut after the last fsync, the file holds every record up
to the last checkpoint but has no summary section. :func:`recover` reads those
records in file order, stops at the first damaged one, and writes them into a
new, complete trial file beside it: the ``trial_start`` metadata and attachments,
every message, a ``/trial/summary`` with outcome ``aborted`` computed from the
recovered events, and ``trial`` metadata saying the file was recovered. The
``.partial`` file itself is kept: nothing a participant produced is deleted.

Two ``.partial`` files hold a trial that finished, and keep its recorded outcome:

- a file the writer finished (:func:`written_to_the_end`) that holds its
  ``/trial/summary`` and its ``trial`` metadata: the run stopped after the file's
  last byte and before its rename. It is copied unchanged, byte for byte, to its
  final name, which is the very file the rename would have made.
- a file cut off after its ``/trial/summary`` message and its ``trial`` metadata,
  while the writer was writing its summary section (the index after the data):
  those two are the last records of a trial's data, so no message is lost. Its
  records are written into a new file, as above, with the recorded summary and
  outcome and ``recovered_from`` in its ``trial`` metadata.
"""

from __future__ import annotations

import os
import shutil
import struct
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import orjson
from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Attachment, Channel, Chunk, Message, Metadata, Schema
from mcap.stream_reader import CRCValidationError, StreamReader, breakup_chunk

from bikesim.errors import InputError, TrialFileError
from bikesim.foundation.measures import compute_measures
from bikesim.foundation.outputs import check_output_file
from bikesim.foundation.streams import StreamDesign
from bikesim.foundation.text import plural
from bikesim.record.channels import TRIAL_SUMMARY, ChannelSpec
from bikesim.record.mcap import TrialWriter, require_file
from bikesim.record.session import fsync_folder, move_without_overwriting, participant_lock

PARTIAL_SUFFIX = ".partial"
MAGIC = b"\x89MCAP0\r\n"
_CHUNK_OPCODE = 0x06
_MESSAGE_OPCODE = 0x05
_LENGTH_NOT_WRITTEN = 2**64 - 1
"""The length the writer puts in a chunk's header while it streams the chunk's compressed
records into the file, and overwrites when the chunk is closed: a chunk that still has it
was cut off mid-write."""


@dataclass(frozen=True, slots=True)
class Damage:
    """Where reading a trial file stopped, and why."""

    offset: int
    """The byte at which the first unreadable record starts."""
    bytes_left: int
    """Bytes from ``offset`` to the end of the file: what is left out."""
    problem: str
    """What is wrong with that record, in plain words."""
    cut_chunk: bool = False
    """The record is the last chunk, cut off while it was being written."""
    seen_messages: int = 0
    """Messages that can be made out in a cut chunk's bytes (left out all the same: the
    chunk's checksum was never written, so they cannot be checked)."""
    seen_until: float | None = None
    """The log time of the last of those [s]."""


@dataclass(frozen=True, slots=True)
class Recovered:
    """What :func:`recover` wrote: the new file, how many messages, up to when [s]."""

    path: Path
    messages: int
    last_time: float
    damage: Damage | None
    outcome: str
    kind: Literal["copied", "recorded", "aborted"]
    """copied: a complete file, copied unchanged; recorded: cut off after the trial's
    summary, so its recorded outcome is kept; aborted: cut off before it."""

    def describe(self) -> str:
        """One line for the operator: what was written, and what, if anything, was lost."""
        upto = f"{plural(self.messages, 'message')}, up to t = {self.last_time:.3f} s"
        if self.kind == "copied":
            return (f"{self.path}: complete (the writer finished it; the run stopped before "
                    f"renaming it): copied unchanged, {upto}, outcome {self.outcome} as recorded")
        damage = self.damage
        if self.kind == "recorded":
            where = "" if damage is None else f", at byte {damage.offset} ({damage.problem})"
            return (f"{self.path}: recovered {upto}, outcome {self.outcome} as recorded: the "
                    f"trial had finished, and the file was cut off after its last message{where}; "
                    "no message is lost")
        head = f"{self.path}: recovered {upto}; outcome aborted."
        if damage is None:
            return f"{head} The file was closed without its trial summary; no message is lost."
        problem = damage.problem[0].upper() + damage.problem[1:]
        if damage.bytes_left == 0:
            return (f"{head} {problem}: every message on disk is recovered, and what was logged "
                    f"after t = {self.last_time:.3f} s never reached the disk.")
        if damage.cut_chunk:
            seen = ("" if not damage.seen_messages or damage.seen_until is None else
                    f" (at least {damage.seen_messages} of them, up to t = "
                    f"{damage.seen_until:.3f} s, in its {plural(damage.bytes_left, 'unchecked byte')})")
            return (f"{head} {problem}: the messages logged after t = {self.last_time:.3f} s "
                    f"are lost{seen}.")
        return (f"{head} {problem}: the {plural(damage.bytes_left, 'byte')} from byte {damage.offset} on "
                f"are left out, and the messages logged after t = {self.last_time:.3f} s are lost.")


def recover(partial: Path, out: Path | None = None) -> Recovered:
    """Rewrite the readable part of ``partial`` as a complete trial file (see the module's
    docstring for the three cases).

    ``out`` defaults to the trial's final name (``trial-NNN.mcap``); an existing
    file is never replaced.
    """
    require_file(partial, "file")
    if out is None:
        if not partial.name.endswith(PARTIAL_SUFFIX):
            raise InputError("is not a .partial trial file; name the output with --out",
                             file=partial)
        out = partial.with_name(partial.name.removesuffix(PARTIAL_SUFFIX))
    # A run holds its participant's folder while it writes there: a .partial it is still
    # writing is no crash's, and a file recovered from it would take the trial's own name.
    with participant_lock(partial.parent):
        return _recover(partial, out)


def _recover(partial: Path, out: Path) -> Recovered:
    """:func:`recover`, its participant's folder held."""
    if out.exists():
        raise InputError("already exists; bikesim never replaces a trial file", file=out)
    check_output_file(out, "--out")
    records, damage = _read_records(partial)
    schemas = {r.id: r for r in records if isinstance(r, Schema)}
    metadata = {r.name: dict(r.metadata) for r in records if isinstance(r, Metadata)}
    if "trial_start" not in metadata:
        raise TrialFileError("holds no bikesim trial_start record; it was not written by "
                             "bikesim or was cut off before the trial began", file=partial)
    messages = [r for r in records if isinstance(r, Message)]
    channels = {r.id: r for r in records if isinstance(r, Channel)}
    last_ns = max((m.log_time for m in messages), default=0)
    summary_ids = {i for i, channel in channels.items() if channel.topic == TRIAL_SUMMARY.topic}
    # The summary message and then the trial metadata are the last records of a trial's data.
    recorded = "outcome" in metadata.get("trial", {}) and any(
        m.channel_id in summary_ids for m in messages)
    if recorded and damage is None and _summary_reads(partial):
        _copy_new(partial, out)
        return Recovered(out, len(messages), last_ns / 1e9, None, metadata["trial"]["outcome"],
                         "copied")
    reason = (f"recovered from {partial.name}: the trial stopped without finishing; "
              f"records up to {last_ns / 1e9:.3f} s were on disk")
    # Not <out>.partial: that may be the very file being recovered. A recovery that fails
    # removes its working file (the .partial it reads stays as it was).
    working = out.with_name(f"{out.name}.recovering")
    if working.exists():  # a recovery killed before it could: the lock says none runs now
        working.unlink()
    try:
        with TrialWriter(out, working) as writer:
            handles: dict[int, Any] = {}
            for channel_id, channel in channels.items():
                if channel.topic == TRIAL_SUMMARY.topic and not recorded:
                    continue
                schema = schemas[channel.schema_id]
                handles[channel_id] = writer.add_channel(ChannelSpec(
                    channel.topic, schema.name, orjson.loads(schema.data)))
            for name, values in metadata.items():
                if name != "trial":
                    writer.add_metadata(name, values)
            for attachment in (r for r in records if isinstance(r, Attachment)):
                writer.add_attachment(attachment.name, attachment.media_type, attachment.data,
                                      attachment.log_time)
            events = []
            for message in messages:
                if message.channel_id not in handles:
                    continue
                writer.write_encoded(handles[message.channel_id], message.log_time, message.data)
                if channels[message.channel_id].topic == "/trial/events":
                    events.append(orjson.loads(message.data))
            if recorded:
                # The trial's own summary and outcome, written before the file was cut off.
                writer.add_metadata("trial", {**metadata["trial"], "recovered_from": partial.name})
            else:
                summary_channel = writer.add_channel(TRIAL_SUMMARY)
                designs = _designs(metadata["trial_start"])
                summary = compute_measures(events, designs, "aborted", reason, last_ns / 1e9)
                writer.write(summary_channel, last_ns, summary)
                writer.add_metadata("trial", {**metadata["trial_start"], "outcome": "aborted",
                                              "reason": reason, "recovered_from": partial.name})
    except BaseException:
        working.unlink(missing_ok=True)
        raise
    return Recovered(out, len(messages), last_ns / 1e9, damage,
                     metadata["trial"]["outcome"] if recorded else "aborted",
                     "recorded" if recorded else "aborted")


def written_to_the_end(path: Path) -> bool:
    """Whether the writer finished ``path``: every record from the header to the footer and
    the closing magic reads, with every chunk's checksum and the data section's checked,
    and the footer points to a summary section (the file's index) that reads."""
    try:
        _, damage = _read_records(path)
    except TrialFileError:
        return False
    return damage is None and _summary_reads(path)


def _summary_reads(path: Path) -> bool:
    try:
        with open(path, "rb") as stream:
            return make_reader(stream, validate_crcs=True).get_summary() is not None
    except (McapError, OSError, ValueError, struct.error, EOFError):
        return False


def _copy_new(source: Path, target: Path) -> None:
    """Copy ``source`` to ``target`` byte for byte, durably, never over an existing file."""
    working = target.with_name(target.name + ".recovering")
    shutil.copyfile(source, working)
    with open(working, "rb") as stream:
        os.fsync(stream.fileno())
    move_without_overwriting(target.parent, working.name, target.name)
    fsync_folder(target.parent)


def _read_records(path: Path) -> tuple[list[Any], Damage | None]:
    """Every record up to the first damaged one, and the damage (None if the file reads to
    its closing magic)."""
    records: list[Any] = []
    with open(path, "rb") as stream:
        if stream.read(8) != MAGIC:
            raise TrialFileError("not an MCAP file", file=path)
        stream.seek(0)
        reader = StreamReader(stream, emit_chunks=True, validate_crcs=True)
        start = len(MAGIC)
        try:
            for record in reader.records:
                # A chunk is broken up here, not by the reader, so that a chunk whose
                # checksum fails is known by where it starts.
                records.extend(breakup_chunk(record, validate_crc=True)
                               if isinstance(record, Chunk) else (record,))
                start = stream.tell()
        except Exception as exc:  # the mcap reader signals damage with many types
            return records, _damage_at(path, start, exc)
    return records, None


def _damage_at(path: Path, offset: int, error: Exception) -> Damage:
    """What is wrong with the record at ``offset``, the first one that did not read."""
    data = path.read_bytes()[offset:]
    left = len(data)
    if left == 0:
        return Damage(offset, 0, "the file ends after its last whole record, before the "
                                 "writer's closing index")
    if left < 9:
        return Damage(offset, left, "the file ends inside the header of a record")
    opcode, length = data[0], struct.unpack_from("<Q", data, 1)[0]
    if opcode == _CHUNK_OPCODE and length == _LENGTH_NOT_WRITTEN:
        seen, until = _messages_in_cut_chunk(data)
        return Damage(offset, left, "the last chunk was cut off mid-write, before its length "
                                    "and checksum were written", True, seen, until)
    if 9 + length > left:
        kind = "a chunk" if opcode == _CHUNK_OPCODE else "a record"
        return Damage(offset, left, f"the file ends inside {kind}, {left} of its {9 + length} "
                                    "bytes on disk")
    if opcode == _CHUNK_OPCODE:
        return Damage(offset, left, f"the chunk at byte {offset} fails its checksum (its bytes "
                                    "changed on disk)" if isinstance(error, CRCValidationError)
                      else f"the chunk at byte {offset} does not decompress "
                           f"({type(error).__name__}: {error})")
    return Damage(offset, left, f"the record at byte {offset} does not read "
                                f"({type(error).__name__}: {error})")


def _messages_in_cut_chunk(data: bytes) -> tuple[int, float | None]:
    """How many messages can be made out in the bytes of a chunk cut off mid-write, and the
    log time of the last one [s]; (0, None) if none can."""
    try:
        compression_at = 9 + 8 + 8 + 8 + 4  # opcode, length, start and end time, size, CRC
        (name_length,) = struct.unpack_from("<I", data, compression_at)
        compression = data[compression_at + 4:compression_at + 4 + name_length].decode()
        body = data[compression_at + 4 + name_length + 8:]  # after the records' length
        if compression == "lz4":
            import lz4.frame  # type: ignore[import-untyped]  # the mcap reader's own LZ4

            # A cut frame decompresses up to its last whole block.
            body = lz4.frame.LZ4FrameDecompressor().decompress(body)
        elif compression:
            return 0, None
    except Exception:  # whatever is there, it is only counted
        return 0, None
    count, last, at = 0, None, 0
    while at + 9 <= len(body):
        opcode, length = body[at], struct.unpack_from("<Q", body, at + 1)[0]
        if at + 9 + length > len(body):
            break
        if opcode == _MESSAGE_OPCODE and length >= 22:
            count += 1
            last = struct.unpack_from("<Q", body, at + 9 + 6)[0]  # after channel id, sequence
        at += 9 + length
    return count, None if last is None else last / 1e9


def _designs(start: dict[str, str]) -> list[StreamDesign]:
    """The trial's stream designs from its ``trial_start`` metadata."""
    return [StreamDesign.from_dict(entry) for entry in orjson.loads(start.get("designs", "[]"))]
