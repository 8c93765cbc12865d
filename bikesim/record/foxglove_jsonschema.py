"""JSON Schemas of Foxglove's well-known messages, derived from the installed foxglove-sdk.

The SDK describes each message by a serialized protobuf ``FileDescriptorSet``
(``foxglove.messages.SceneUpdate.get_schema().data``). :func:`derive` turns it
into the JSON Schema of the message's JSON encoding with the rules of
Foxglove's own generator for its published schemas (foxglove-sdk,
``typescript/schemas/src/internal/generateJsonSchema.ts`` and the files it
writes to ``schemas/jsonschema/``):

- a message is ``{"title": "foxglove.<Name>", "type": "object", "properties",
  "required"}``, every field inlined under its snake_case name; every field is
  required unless the ``.proto`` marks it ``optional``;
- ``google.protobuf.Timestamp`` is ``time``: ``{sec: integer ≥ 0, nsec: integer
  0…999 999 999}``; ``google.protobuf.Duration`` is ``duration``: ``{sec: integer,
  nsec: integer 0…999 999 999}`` (neither lists required members);
- ``double`` and ``float`` are numbers; the integer types are integers, the
  unsigned ones (``uint32``, ``fixed32``, ``uint64``, ``fixed64``) with minimum 0;
- ``bytes`` is a base64 string (``contentEncoding: base64``);
- an enum is an integer, ``oneOf`` a ``const`` per value titled with its name;
- a repeated field is an array of its element.

The descriptor carries no comments, so the derived schemas have no
``description`` keywords. bikesim ships the derived schemas as package data
(``bikesim/record/schemas``) so that writing a trial needs no protobuf; a test
derives them again from the installed SDK and compares. Regenerate them with
``python -m bikesim.record.foxglove_jsonschema``.

``google.protobuf`` (PyPI ``protobuf``) is imported only when deriving.
"""

from __future__ import annotations

import importlib
import json
import sys
from pathlib import Path
from typing import Any

SCHEMA_FOLDER = Path(__file__).with_name("schemas")
"""Where the derived schemas are shipped, one ``<schema name>.json`` each."""

SHIPPED = ("foxglove.FrameTransforms", "foxglove.SceneUpdate")
"""The Foxglove messages whose schemas bikesim ships (the 3-D replay's ``/tf`` and ``/scene``)."""

# FieldDescriptorProto.Type numbers (google/protobuf/descriptor.proto).
_DOUBLE, _FLOAT, _INT64, _UINT64, _INT32, _FIXED64, _FIXED32, _BOOL, _STRING = 1, 2, 3, 4, 5, 6, 7, 8, 9
_MESSAGE, _BYTES, _UINT32, _ENUM, _SFIXED32, _SFIXED64, _SINT32, _SINT64 = 11, 12, 13, 14, 15, 16, 17, 18
_LABEL_REPEATED = 3

_SCALARS: dict[int, dict[str, Any]] = {
    _DOUBLE: {"type": "number"},
    _FLOAT: {"type": "number"},
    _INT32: {"type": "integer"},
    _SINT32: {"type": "integer"},
    _SFIXED32: {"type": "integer"},
    _INT64: {"type": "integer"},
    _SINT64: {"type": "integer"},
    _SFIXED64: {"type": "integer"},
    _UINT32: {"type": "integer", "minimum": 0},
    _FIXED32: {"type": "integer", "minimum": 0},
    _UINT64: {"type": "integer", "minimum": 0},
    _FIXED64: {"type": "integer", "minimum": 0},
    _BOOL: {"type": "boolean"},
    _STRING: {"type": "string"},
    _BYTES: {"type": "string", "contentEncoding": "base64"},
}

_NSEC = {"type": "integer", "minimum": 0, "maximum": 999_999_999}
_WELL_KNOWN: dict[str, dict[str, Any]] = {
    ".google.protobuf.Timestamp": {
        "type": "object", "title": "time",
        "properties": {"sec": {"type": "integer", "minimum": 0}, "nsec": _NSEC},
    },
    ".google.protobuf.Duration": {
        "type": "object", "title": "duration",
        "properties": {"sec": {"type": "integer"}, "nsec": _NSEC},
    },
}


def _copy(value: Any) -> Any:
    """A deep copy of plain JSON data, so no two places of a schema share a dict."""
    return json.loads(json.dumps(value))


class _Descriptors:
    """The messages and enums of a FileDescriptorSet, by fully qualified name (``.pkg.Name``)."""

    def __init__(self, data: bytes) -> None:
        # Imported here: only deriving needs protobuf (the shipped schemas do not).
        descriptor_pb2 = importlib.import_module("google.protobuf.descriptor_pb2")
        files = descriptor_pb2.FileDescriptorSet.FromString(data).file
        self.messages: dict[str, Any] = {}
        self.enums: dict[str, tuple[str, Any]] = {}
        """Each enum's JSON Schema title and descriptor."""
        for file in files:
            prefix = f".{file.package}" if file.package else ""
            for enum in file.enum_type:
                self.enums[f"{prefix}.{enum.name}"] = (f"{file.package}.{enum.name}".lstrip("."), enum)
            for message in file.message_type:
                self._add_message(file.package, prefix, message, "")

    def _add_message(self, package: str, prefix: str, message: Any, outer: str) -> None:
        name = f"{prefix}.{message.name}"
        self.messages[name] = message
        for enum in message.enum_type:
            # Foxglove names a message's nested enum after both, e.g. SceneEntityDeletionType.
            title = f"{package}.{outer}{message.name}{enum.name}".lstrip(".")
            self.enums[f"{name}.{enum.name}"] = (title, enum)
        for nested in message.nested_type:
            self._add_message(package, name, nested, f"{outer}{message.name}")


def _message_schema(descriptors: _Descriptors, full_name: str, seen: tuple[str, ...]) -> dict[str, Any]:
    if full_name in seen:
        raise ValueError(f"{full_name} contains itself; a JSON Schema without $ref cannot inline it")
    message = descriptors.messages[full_name]
    properties: dict[str, Any] = {}
    required: list[str] = []
    for field in message.field:
        if field.type == _MESSAGE:
            well_known = _WELL_KNOWN.get(field.type_name)
            schema = (_copy(well_known) if well_known is not None
                      else _message_schema(descriptors, field.type_name, (*seen, full_name)))
        elif field.type == _ENUM:
            title, enum = descriptors.enums[field.type_name]
            schema = {
                "title": title,
                "oneOf": [{"title": value.name, "const": value.number} for value in enum.value],
            }
        elif field.type in _SCALARS:
            schema = _copy(_SCALARS[field.type])
        else:
            raise ValueError(f"{full_name}.{field.name}: protobuf field type {field.type} has no "
                             f"JSON Schema rule")
        if field.label == _LABEL_REPEATED:
            schema = {"type": "array", "items": schema}
        properties[field.name] = schema
        if not field.proto3_optional:
            required.append(field.name)
    return {"title": full_name.lstrip("."), "type": "object", "properties": properties,
            "required": required}


def derive_from_descriptor(schema_name: str, data: bytes) -> dict[str, Any]:
    """The JSON Schema of message ``schema_name`` (e.g. ``foxglove.SceneUpdate``), from the
    serialized ``FileDescriptorSet`` ``data`` that describes it."""
    descriptors = _Descriptors(data)
    full_name = f".{schema_name}"
    if full_name not in descriptors.messages:
        raise ValueError(f"the descriptor does not describe {schema_name}")
    schema = _message_schema(descriptors, full_name, ())
    return {
        "title": schema["title"],
        "$comment": "Derived from foxglove-sdk's protobuf descriptor with the rules of Foxglove's "
                    "JSON Schema generator",
        "type": "object",
        "properties": schema["properties"],
        "required": schema["required"],
    }


def derive(schema_name: str) -> dict[str, Any]:
    """The JSON Schema of the Foxglove message ``schema_name`` (``foxglove.<Name>``), derived
    from the installed foxglove-sdk's protobuf descriptor of it."""
    import foxglove.messages

    prefix, _, name = schema_name.partition(".")
    message_class = getattr(foxglove.messages, name, None) if prefix == "foxglove" else None
    if message_class is None:
        raise ValueError(f"foxglove-sdk has no message {schema_name}")
    schema = message_class.get_schema()
    if schema.encoding != "protobuf" or schema.name != schema_name:
        raise ValueError(f"foxglove-sdk describes {schema_name} as {schema.name} in "
                         f"{schema.encoding}, not protobuf")
    return derive_from_descriptor(schema_name, bytes(schema.data))


def schema_text(schema: dict[str, Any]) -> str:
    """A schema as it is shipped: indented JSON, keys in generation order, final newline."""
    return json.dumps(schema, indent=2, ensure_ascii=False) + "\n"


def write_shipped(folder: Path = SCHEMA_FOLDER) -> list[Path]:
    """Derive the :data:`SHIPPED` schemas and write them to ``folder``; returns the files."""
    folder.mkdir(parents=True, exist_ok=True)
    written = []
    for name in SHIPPED:
        path = folder / f"{name}.json"
        path.write_text(schema_text(derive(name)), encoding="utf-8")
        written.append(path)
    return written


def load_shipped(schema_name: str) -> dict[str, Any]:
    """A shipped schema (no protobuf needed)."""
    path = SCHEMA_FOLDER / f"{schema_name}.json"
    loaded: dict[str, Any] = json.loads(path.read_text(encoding="utf-8"))
    return loaded


if __name__ == "__main__":
    for written_path in write_shipped():
        sys.stdout.write(f"{written_path}\n")
