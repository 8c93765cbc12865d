"""A trial file opened for review: metadata, events, summary and one DataFrame per channel.

Tables are decoded straight from the file's chunks, and only the chunks that
hold the requested channel: the chunk index in the MCAP summary section says
which, and each chunk's message index says where that channel's messages sit
inside it, so the records of the other channels are never parsed. Each
table's JSON payloads are decoded by one ``orjson`` call.
"""

from __future__ import annotations

import itertools
import struct
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import IO, Any

import numpy as np
import orjson
import pandas as pd
from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.reader import make_reader
from mcap.records import Chunk, ChunkIndex, MessageIndex
from mcap.stream_reader import get_chunk_data_stream
from ruamel.yaml import YAML

from bikesim.errors import InputError, TrialFileError
from bikesim.foundation.frames import VEHICLE_FIELDS
from bikesim.record.channels import TRIAL_EVENTS, TRIAL_SUMMARY, ChannelSpec
from bikesim.record.mcap import PROFILE, require_file

MAGIC = b"\x89MCAP0\r\n"
VEHICLES_TOPIC = "/traffic/vehicles"
RESOLVED_EXPERIMENT = "experiment.resolved.yaml"

# A message record: opcode (1), record length (8), then channel id (2), sequence (4),
# log_time (8) and publish_time (8) before the payload.
_RECORD_HEAD = 1 + 8
_MESSAGE_HEAD = 2 + 4 + 8 + 8
_MESSAGE_FIELDS = struct.Struct("<BQHIQ")  # opcode, length, channel id, sequence, log_time


@dataclass(frozen=True, slots=True)
class _Layout:
    """What the MCAP summary section says about a file: its channels and chunks."""

    topics: dict[int, str]  # channel id → topic
    encodings: dict[str, str]  # topic → message encoding
    chunks: tuple[ChunkIndex, ...]  # in file order


class TrialView:
    """A finished bikesim trial file, read back for review (see :func:`open_trial`).

    ``metadata`` is the ``trial`` metadata record as written (strings; ``trial_start``
    where the file has no ``trial``), ``summary``
    the last ``/trial/summary`` message, ``events`` every ``/trial/events`` message
    in log-time order. :meth:`table` decodes one channel into a DataFrame.
    """

    def __init__(self, path: Path, layout: _Layout, metadata: dict[str, str]) -> None:
        self.path = path
        self._layout = layout
        self.metadata = metadata
        self._tables: dict[str, pd.DataFrame] = {}
        summaries = self._messages(TRIAL_SUMMARY.topic)
        if not summaries:
            raise TrialFileError("the trial file has no /trial/summary message", file=path)
        self.summary: dict[str, Any] = summaries[-1][1]
        _check_message(path, TRIAL_SUMMARY, self.summary)

    @property
    def topics(self) -> list[str]:
        """The file's channels, in the order they were added."""
        return list(dict.fromkeys(self._layout.topics[key] for key in sorted(self._layout.topics)))

    @cached_property
    def events(self) -> list[dict[str, Any]]:
        """Every ``/trial/events`` message (kind, t [s], details), in log-time order."""
        events = [event for _stamp, event in self._messages(TRIAL_EVENTS.topic)]
        for event in events:
            _check_message(self.path, TRIAL_EVENTS, event)
        return events

    @cached_property
    def attachments(self) -> dict[str, bytes]:
        """The file's attachments by name (the resolved experiment, the SUMO network, …),
        read when first asked for: a folder of trials is reviewed without them."""
        try:
            with open(self.path, "rb") as stream:
                reader = make_reader(stream, validate_crcs=True)
                return {a.name: bytes(a.data) for a in reader.iter_attachments()}
        except Exception as exc:
            raise TrialFileError(f"unreadable attachments ({type(exc).__name__}: {exc})",
                                 file=self.path) from None

    @cached_property
    def experiment(self) -> dict[str, Any]:
        """The experiment as resolved for the run (the ``experiment.resolved.yaml`` attachment)."""
        data = self.attachments.get(RESOLVED_EXPERIMENT)
        if data is None:
            raise TrialFileError(f"the trial file has no {RESOLVED_EXPERIMENT} attachment",
                                 file=self.path)
        try:
            loaded = YAML(typ="safe").load(data.decode())
        except Exception as exc:  # ruamel signals bad YAML with many types
            raise TrialFileError(f"its {RESOLVED_EXPERIMENT} attachment is not YAML "
                                 f"({type(exc).__name__})", file=self.path) from None
        if not isinstance(loaded, dict):
            raise TrialFileError(f"its {RESOLVED_EXPERIMENT} attachment is not a mapping",
                                 file=self.path)
        return loaded

    def table(self, topic: str) -> pd.DataFrame:
        """One channel as a DataFrame: ``t`` (log time [s] since the trial started), then one
        column per message field, rows in log-time order.

        A message's own ``t`` field (the event time on ``/trial/events``, the SUMO state's
        time on ``/traffic/vehicles``) is the column ``message_t``. ``/traffic/vehicles``
        has one row per (time, vehicle), with the columns of ``VEHICLE_FIELDS``.
        """
        return self.tables([topic])[topic]

    def tables(self, topics: Iterable[str] | None = None) -> dict[str, pd.DataFrame]:
        """:meth:`table` of each of ``topics`` (default: every channel), read in one pass."""
        wanted = self.topics if topics is None else list(dict.fromkeys(topics))
        for topic in wanted:
            if topic not in self.topics:
                raise InputError(f"has no channel {topic} (its channels: {', '.join(self.topics)})",
                                 file=self.path)
        missing = [topic for topic in wanted if topic not in self._tables]
        if missing:
            for topic, (stamps, payloads) in self._raw(missing).items():
                self._tables[topic] = self._frame(topic, stamps, payloads)
        return {topic: self._tables[topic].copy() for topic in wanted}

    def _decode(self, topic: str, payloads: list[bytes]) -> list[Any]:
        """The JSON messages, decoded by one call: the payloads joined into one array."""
        encoding = self._layout.encodings.get(topic, "json")
        if encoding != "json":
            raise TrialFileError(f"its channel {topic} is encoded as {encoding!r}; a bikesim "
                                 "trial's channels are JSON", file=self.path)
        try:
            messages = orjson.loads(b"[" + b",".join(payloads) + b"]")
        except orjson.JSONDecodeError:
            messages = None
        # A payload that is not one JSON value would also shift the count.
        if not isinstance(messages, list) or len(messages) != len(payloads):
            raise TrialFileError(f"its {topic} messages are not one JSON value each", file=self.path)
        return messages

    def _frame(self, topic: str, stamps: list[int], payloads: list[bytes]) -> pd.DataFrame:
        messages = self._decode(topic, payloads)
        try:
            if topic == VEHICLES_TOPIC:
                frame = _vehicle_table(stamps, messages)
            else:
                frame = _message_table(stamps, messages)
        except (KeyError, TypeError, ValueError, AttributeError) as exc:
            raise TrialFileError(f"its {topic} messages do not fit the channel's schema "
                                 f"({type(exc).__name__}: {exc})", file=self.path) from None
        if not _ascending(stamps):
            # Stable, so messages with equal stamps keep their file order, as the mcap
            # reader's log-time order does.
            frame = frame.sort_values("t", kind="stable", ignore_index=True)
        return frame

    def _messages(self, topic: str) -> list[tuple[int, Any]]:
        """(log_time [ns], decoded JSON) of every message on ``topic``, in log-time order."""
        stamps, payloads = self._raw([topic])[topic]
        pairs = list(zip(stamps, self._decode(topic, payloads), strict=True))
        if not _ascending(stamps):
            pairs.sort(key=lambda pair: pair[0])  # stable: file order among equal stamps
        return pairs

    def _raw(self, topics: list[str]) -> dict[str, tuple[list[int], list[bytes]]]:
        try:
            with open(self.path, "rb") as stream:
                if self._layout.chunks:
                    return _read_topics(stream, self._layout, topics)
                # Without chunk indexes there is nothing to seek by: the reader scans the file.
                found: dict[str, tuple[list[int], list[bytes]]] = {name: ([], []) for name in topics}
                reader = make_reader(stream, validate_crcs=True)
                for _schema, channel, message in reader.iter_messages(topics=topics,
                                                                      log_time_order=False):
                    found[channel.topic][0].append(message.log_time)
                    found[channel.topic][1].append(message.data)
                return found
        except TrialFileError:
            raise
        except Exception as exc:
            # Damage shows up as many types (CRC, zstd, struct, EOF errors); whatever it is,
            # the user gets one line.
            raise TrialFileError(f"unreadable or damaged MCAP file ({type(exc).__name__}: {exc})",
                                 file=self.path) from None


def open_trial(path: Path | str) -> TrialView:
    """Open a finished bikesim trial file; anything else is a :class:`TrialFileError`."""
    path = Path(path)
    require_file(path)
    try:
        with open(path, "rb") as stream:
            if stream.read(len(MAGIC)) != MAGIC:
                raise TrialFileError("not an MCAP file", file=path)
            stream.seek(-len(MAGIC), 2)
            if stream.read(len(MAGIC)) != MAGIC:
                # A finished MCAP file ends with the magic too; the reader would only say
                # that the bytes where its footer should be make no record.
                raise TrialFileError("unreadable or truncated MCAP file (it does not end with the "
                                     "MCAP end marker: cut short or never finished)", file=path)
            stream.seek(0)
            reader = make_reader(stream, validate_crcs=True)
            header = reader.get_header()
            if header.profile != PROFILE:
                raise TrialFileError(f"an MCAP file written by {header.library or 'another tool'}"
                                     f" (profile {header.profile!r}), not a bikesim trial", file=path)
            summary = reader.get_summary()
            if summary is None:
                raise TrialFileError("an MCAP file without a summary section (unfinished?)",
                                     file=path)
            layout = _Layout({cid: channel.topic for cid, channel in summary.channels.items()},
                             {channel.topic: channel.message_encoding
                              for channel in summary.channels.values()},
                             tuple(sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset)))
            records = {record.name: dict(record.metadata) for record in reader.iter_metadata()}
            # "trial" is written at the end with the outcome; "trial_start" before the first
            # tick, so that a file recovered from a crash has it too.
            metadata = records.get("trial", records.get("trial_start", {}))
            index = metadata.get("trial_index")
            if index is not None and not (index.isascii() and index.isdigit()):
                raise TrialFileError("must be a whole number (the trial's index, from 1)", file=path,
                                     field="trial metadata trial_index", value=index, has_value=True)
    except TrialFileError:
        raise
    except Exception as exc:
        raise TrialFileError(f"unreadable or truncated MCAP file ({type(exc).__name__}: {exc})",
                             file=path) from None
    return TrialView(path, layout, metadata)


_VALIDATORS: dict[str, Any] = {}  # jsonschema validators by channel topic, made when first used


def _validator(channel: ChannelSpec) -> Any:
    if channel.topic not in _VALIDATORS:
        # Imported when first needed: a command that reads no trial file does not pay for it.
        import jsonschema

        _VALIDATORS[channel.topic] = jsonschema.Draft202012Validator(channel.schema)
    return _VALIDATORS[channel.topic]


_JSON_TYPES = {"number": "a number", "integer": "a whole number", "string": "a string",
               "boolean": "true or false", "object": "an object", "array": "a list", "null": "null"}


def _check_message(path: Path, channel: ChannelSpec, message: Any) -> None:
    """Refuse a message that does not fit its channel's schema as bikesim declares it (the
    schema the recorder writes into the file): one line naming the file, the channel and
    the field, so that the review never trips over a missing or mistyped value."""
    import jsonschema

    error = jsonschema.exceptions.best_match(_validator(channel).iter_errors(message))
    if error is None:
        return
    field = channel.topic + " " + "".join(
        f"[{part}]" if isinstance(part, int) else f".{part}" for part in error.path).lstrip(".")
    rule = f"(the channel's schema {channel.schema_name})"
    if error.validator == "required":
        missing = next(name for name in error.validator_value if name not in error.instance)
        raise TrialFileError(f"missing {rule}", file=path,
                             field=f"{field}.{missing}" if error.path else f"{field}{missing}")
    if error.validator == "type":
        allowed = error.validator_value if isinstance(error.validator_value, list) \
            else [error.validator_value]
        problem = "must be " + " or ".join(_JSON_TYPES.get(str(name), str(name)) for name in allowed)
    elif error.validator == "enum":
        problem = f"must be one of {', '.join(map(str, error.validator_value))}"
    else:
        problem = f"breaks the rule {error.validator!r}"
    raise TrialFileError(f"{problem} {rule}", file=path, field=field.rstrip(),
                         value=error.instance, has_value=True)


def _ascending(stamps: list[int]) -> bool:
    return all(a <= b for a, b in itertools.pairwise(stamps))


def _read_topics(stream: IO[bytes], layout: _Layout, topics: list[str],
                 ) -> dict[str, tuple[list[int], list[bytes]]]:
    """(log_times [ns], JSON payloads) of every message on each of ``topics``, in file order,
    decompressing each chunk that holds any of them once."""
    channels: dict[int, str] = {cid: name for cid, name in layout.topics.items() if name in topics}
    found: dict[str, tuple[list[int], list[bytes]]] = {name: ([], []) for name in topics}
    for chunk_index in layout.chunks:
        indexed = chunk_index.message_index_offsets
        index_offsets = [offset for cid, offset in indexed.items() if cid in channels]
        if indexed and not index_offsets:
            continue  # the chunk's message indexes say it holds none of these channels
        data = _chunk_data(stream, chunk_index)
        if indexed:
            offsets = sorted(offset for index_offset in index_offsets
                             for _stamp, offset in _message_index(stream, index_offset).records)
        else:
            offsets = list(_message_offsets(data, set(channels)))
        for offset in offsets:
            opcode, length, channel, _sequence, stamp = _MESSAGE_FIELDS.unpack_from(data, offset)
            if opcode != Opcode.MESSAGE or channel not in channels:
                raise ValueError(f"a message index points at no message of its channel "
                                 f"(chunk at byte {chunk_index.chunk_start_offset})")
            stamps, payloads = found[channels[channel]]
            stamps.append(stamp)
            payloads.append(data[offset + _RECORD_HEAD + _MESSAGE_HEAD:offset + _RECORD_HEAD + length])
    return found


def _chunk_data(stream: IO[bytes], chunk_index: ChunkIndex) -> bytes:
    """A chunk's records, decompressed and checked against its CRC."""
    stream.seek(chunk_index.chunk_start_offset + _RECORD_HEAD)
    chunk = Chunk.read(ReadDataStream(stream))
    records, size = get_chunk_data_stream(chunk, validate_crc=True)
    return records.read(size)


def _message_index(stream: IO[bytes], offset: int) -> MessageIndex:
    stream.seek(offset + _RECORD_HEAD)
    index: MessageIndex = MessageIndex.read(ReadDataStream(stream))
    return index


def _message_offsets(data: bytes, wanted: set[int]) -> Iterator[int]:
    """Offsets of the messages of ``wanted`` channels in a chunk that has no message index."""
    offset = 0
    while offset < len(data):
        opcode, length = struct.unpack_from("<BQ", data, offset)
        if opcode == Opcode.MESSAGE and struct.unpack_from("<H", data, offset + _RECORD_HEAD)[0] in wanted:
            yield offset
        offset += _RECORD_HEAD + length


def _message_table(stamps: list[int], messages: list[Any]) -> pd.DataFrame:
    fields: dict[str, None] = {}
    for message in messages:
        fields.update(dict.fromkeys(message))
    data: dict[str, Any] = {"t": np.asarray(stamps, dtype=np.int64) / 1e9}
    for key in fields:
        # pandas makes numbers with gaps (a field some messages lack) a float column.
        data["message_t" if key == "t" else key] = [message.get(key) for message in messages]
    return pd.DataFrame(data, index=pd.RangeIndex(len(messages)))


def _vehicle_table(stamps: list[int], messages: list[Any]) -> pd.DataFrame:
    counts = [len(message["vehicles"]) for message in messages]
    rows = [row for message in messages for row in message["vehicles"]]
    data: dict[str, Any] = {
        "t": np.repeat(np.asarray(stamps, dtype=np.int64) / 1e9, counts),
        "message_t": np.repeat(np.asarray([m["t"] for m in messages], dtype=np.float64), counts),
    }
    # Files written before rows said where their position came from hold the fields before
    # `from_sumo`; they still read, without that column.
    fields = VEHICLE_FIELDS[:len(rows[0])] if rows and len(rows[0]) == len(VEHICLE_FIELDS) - 1 \
        else VEHICLE_FIELDS
    by_field = list(zip(*rows, strict=True)) if rows else [()] * len(fields)
    for name, values in zip(fields, by_field, strict=True):
        data[name] = (np.asarray(values, dtype=object) if name in {"id", "type", "lane"}
                      else np.asarray(values, dtype=bool) if name == "from_sumo"
                      else np.asarray(values, dtype=np.float64))
    return pd.DataFrame(data)
